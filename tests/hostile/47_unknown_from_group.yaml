# expect: 5: 'from: motr' names no parameter group; did you mean 'motor'?
params: {motor: {K: 1}}
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  g: {type: gain, from: motr}
  c: {type: clock}
connections: [c.t -> g.u]
