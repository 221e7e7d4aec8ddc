# expect: 5: refers to itself
params: {a: $b, b: $a}
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  k: {type: constant, value: $a}
