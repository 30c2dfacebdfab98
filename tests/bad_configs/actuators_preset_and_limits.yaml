# expect: verify.actuators.limits
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
verify: {actuators: {preset: remus100, limits: [60, 2, 3, 2, 1.5]}}
