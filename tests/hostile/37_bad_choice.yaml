# expect: 5: parameter 'norm' must be one of max, euclid
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: clock}
  m: {type: bound_monitor, norm: l1}
connections: [c.t -> m.u, c.t -> m.ref]
