# expect: 4: division by zero
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  k: {type: constant, value: '= 1/0'}
