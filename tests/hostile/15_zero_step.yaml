# expect: 2: simulation.step must be a positive number, got 0
simulation: {t_end: 1.0, step: 0}
blocks:
  c: {type: constant, value: 1.0}
  g: {type: gain, K: 2.0}
  v: {type: constant, value: [1.0, 2.0]}
connections: [c.y -> g.u]
