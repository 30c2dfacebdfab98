# expect: verify.disturbance[0].value
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
verify: {disturbance: [{type: constant, value: [1, 2]}]}
