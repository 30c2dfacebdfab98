# expect: design.for_any_order
followers: [F1, F2]
modes:
  G1: {edges: [[F1, F2]], leader: [F1]}
  G2: {edges: [[F1, F2]], leader: [F2]}
schedule: {order: cyclic, dwell: 0.5}
design: {for_any_order: true}
