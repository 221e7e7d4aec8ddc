# expect: 9: input 'g.u' has two drivers: 'c.y' and 'v.y[0]'
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: constant, value: 1.0}
  g: {type: gain, K: 2.0}
  v: {type: constant, value: [1.0, 2.0]}
connections:
  - c.y -> g.u
  - v.y[0] -> g.u
