# expect: 6: unsupported YAML
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c:
    type: constant
    value: !!python/name:os.system
