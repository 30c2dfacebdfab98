# expect: verify.sensing.nosie
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
verify: {sensing: {rate: 10, nosie: 0.05}}
