# expect: 2: is outside the diagram's folder
include: [../../pyproject.toml]
blocks: {c: {type: clock}}
