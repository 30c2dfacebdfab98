# expect: schedule.sequence
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2]], leader: [F1]}
  G2: {edges: [[F3, F4]], leader: [F1]}
schedule: {dwell: 0.5}
