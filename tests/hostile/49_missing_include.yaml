# expect: 2: include 'nope.yaml': no such file
include: [nope.yaml]
blocks: {c: {type: clock}}
