# expect: 2: unknown simulation setting 'tend'
simulation: {t_end: 1.0, step: 1.0e-3, tend: 2}
blocks:
  c: {type: clock}
