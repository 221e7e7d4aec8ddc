# expect: 5: block 'g': input 'u' is not connected
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: {type: constant, value: 1.0}
  g: {type: gain, K: 2.0}
  v: {type: constant, value: [1.0, 2.0]}
connections: []
