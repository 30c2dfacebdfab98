# expect: modes.G1.edge
followers: [F1, F2, F3, F4]
modes:
  G1: {edge: [[F1, F2]], leader: [F1]}
