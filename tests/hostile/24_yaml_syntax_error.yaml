# expect: 2: YAML syntax error
simulation: {t_end: 1.0, step: 1.0e-3
blocks:
  c: {type: clock}
