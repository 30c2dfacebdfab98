# expect: verify.actuators.time_constant
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
verify: {actuators: {time_constant: [1, 0.1]}}
