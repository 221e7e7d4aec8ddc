# expect: 5: algebraic loop: a -> b -> a
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  one: {type: constant, value: 1.0}
  a: {type: sum, signs: '++'}
  b: {type: gain, K: 0.5}
connections: [one.y -> a.u1, a.y -> b.u, b.y -> a.u2]
