# expect: 4: parameter 't0' is in s; '300 mA' is not
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  s: {type: step, t0: 300 mA}
