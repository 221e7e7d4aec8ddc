# expect: 2: 'include' must be a file name or a list
include: {a: 1}
blocks: {c: {type: clock}}
