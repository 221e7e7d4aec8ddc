# expect: 4: unsupported YAML tag
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  c: !!python/object:os.system {}
