# expect: 4: parameter 't0' must be a number, got 'soon'
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  s: {type: step, t0: soon}
