# expect: 4: power too large
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  k: {type: constant, value: '= 10**10**10'}
