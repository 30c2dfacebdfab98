# expect: verify.start.spread
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
verify: {start: {spread: -1}}
