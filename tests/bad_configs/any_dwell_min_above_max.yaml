# expect: schedule.dwell
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2], [F2, F3], [F3, F4]], leader: [F1]}
  G2: {edges: [[F1, F2]], leader: [F1]}
  G3: {edges: [[F3, F4]], leader: [F4]}
schedule: {order: any, dwell: {min: 1.0, max: 0.5}, window: 2}
