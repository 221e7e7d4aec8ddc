# expect: 4: unsupported syntax
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  k: {type: constant, value: '= __import__(1)'}
