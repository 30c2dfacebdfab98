# expect: design.for_any_order
followers: [F1, F2]
modes:
  G1: {edges: [[F1, F2]], leader: [F1]}
  G2: {edges: [[F1, F2]], leader: [F2]}
schedule: {order: any, dwell: 0.5, window: 1}
design: {for_any_order: true, for_network: true}
verify: {sensing: {rate: 10}}
