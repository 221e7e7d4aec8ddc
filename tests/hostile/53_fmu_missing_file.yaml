# expect: 4: nope.fmu
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  f: {type: fmu, path: nope.fmu}
