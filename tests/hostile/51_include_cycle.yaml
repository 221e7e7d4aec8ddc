# expect: -: include cycle
include: [_inc/cycle_a.yaml]
blocks: {c: {type: clock}}
