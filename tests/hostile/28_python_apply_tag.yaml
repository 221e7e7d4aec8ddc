# expect: 4: unsupported YAML
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: !!python/object/apply:os.system [echo hi]
