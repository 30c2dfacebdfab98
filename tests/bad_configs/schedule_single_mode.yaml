# expect: schedule
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
schedule: {dwell: 0.5}
