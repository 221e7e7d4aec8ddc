# expect: 1: defines no blocks
simulation: {t_end: 1.0, step: 1.0e-3}
