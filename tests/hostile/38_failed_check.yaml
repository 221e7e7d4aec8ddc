# expect: 5: parameter 'tol' must be > 0
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: clock}
  m: {type: bound_monitor, tol: -1}
connections: [c.t -> m.u, c.t -> m.ref]
