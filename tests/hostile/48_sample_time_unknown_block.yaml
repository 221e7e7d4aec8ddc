# expect: 2: sample_times: unknown block 'gg'
simulation: {t_end: 1.0, step: 1.0e-3, sample_times: {gg: 0.01}}
blocks:
  c: {type: clock}
