# expect: verify.actuators.time_constant
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
verify: {actuators: {limits: [60, 2, 3, 2, 1.5], time_constant: -0.1}}
