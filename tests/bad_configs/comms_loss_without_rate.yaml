# expect: verify.comms.loss
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
verify: {comms: {loss: 0.1}}
