# expect: 4: block 'a.b' must be a mapping
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  a.b: 3
