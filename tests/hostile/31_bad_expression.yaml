# expect: 4: invalid expression
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  k: {type: constant, value: '= 2 * (3'}
