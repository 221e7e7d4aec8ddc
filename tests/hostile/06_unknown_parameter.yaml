# expect: 6: unknown parameter 'KK'; did you mean 'K'?
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  g:
    type: gain
    KK: 2.0
  c: {type: clock}
connections: [c.t -> g.u]
