# expect: schedule.follows.G1
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2], [F2, F3], [F3, F4]], leader: [F1]}
  G2: {edges: [[F1, F2]], leader: [F1]}
schedule: {order: any, dwell: 0.5, window: 1, follows: {G1: [G1, G2]}}
