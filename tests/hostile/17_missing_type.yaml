# expect: 7: block 'x' has no 'type'
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: constant, value: 1.0}
  g: {type: gain, K: 2.0}
  v: {type: constant, value: [1.0, 2.0]}
  x: {K: 1}
connections: [c.y -> g.u]
