# expect: 5: unknown parameter 'gian'; did you mean 'gain'?
params: {gain: 2.0}
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  k: {type: constant, value: $gian}
