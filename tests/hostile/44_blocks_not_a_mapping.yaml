# expect: 3: 'blocks' must map block names
simulation: {t_end: 1.0, step: 1.0e-3}
blocks: [a, b]
