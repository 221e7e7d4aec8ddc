# expect: 7: input 'u2' has width 2 but 'u1' has width 1
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: constant, value: 1.0}
  g: {type: gain, K: 2.0}
  v: {type: constant, value: [1.0, 2.0]}
  s: {type: sum, signs: '+-'}
connections:
  - c.y -> g.u
  - c.y -> s.u1
  - v.y -> s.u2
