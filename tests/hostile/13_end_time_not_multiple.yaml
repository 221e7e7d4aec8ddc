# expect: 2: t_end 1.00005 s is not an integer multiple
simulation: {t_end: 1.00005, step: 1.0e-3}
blocks:
  c: {type: constant, value: 1.0}
  g: {type: gain, K: 2.0}
  v: {type: constant, value: [1.0, 2.0]}
connections: [c.y -> g.u]
