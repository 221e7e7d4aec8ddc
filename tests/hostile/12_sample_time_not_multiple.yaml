# expect: 5: sample time 0.0025 s is not an integer multiple of the step
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: constant, value: 1.0}
  g: {type: gain, K: 2.0, sample_time: 2.5e-3}
  v: {type: constant, value: [1.0, 2.0]}
connections: [c.y -> g.u]
