# expect: 2: not a YAML file (.yaml or .yml)
include: [../../pyproject.toml]
blocks: {c: {type: clock}}
