# expect: 4: must be a number
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  s: {type: step, t0: !!binary aGVsbG8=}
