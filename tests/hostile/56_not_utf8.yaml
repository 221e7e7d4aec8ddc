# expect: -: not UTF-8 text
blocks: {c: {type: ÿþ}}
