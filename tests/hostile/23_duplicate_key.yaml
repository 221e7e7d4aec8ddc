# expect: 5: duplicate key 'c' (first at line 4)
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: clock}
  c: {type: clock}
