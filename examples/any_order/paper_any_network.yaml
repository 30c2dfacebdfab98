# Every admissible order of the paper's switching set, flown over a sampled acoustic network: each
# vehicle senses its neighbours at 10 Hz with 0.1 s latency and receives their estimates at 10 Hz
# 0.1 s late. Every dwell (0.5 s) is a whole number of the network's event period (0.1 s), so every
# piece of every signal meets the events at the same phase and the any-order certificate is computed
# on the lifted maps of the network certificate. The gains are the for_any_order design's.
schema: uuvsynth/topology/1
name: paper-any-order-network
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2], [F2, F3], [F3, F4]], leader: [F1]}
  G2: {edges: [[F1, F2]], leader: [F1]}
  G3: {edges: [[F3, F1], [F1, F2], [F3, F4]], leader: [F3]}
  G4: {edges: [[F3, F4], [F1, F2]], leader: [F4]}
schedule:
  sequence: [G1, G2, G3, G4]
  order: any
  dwell: 0.5
  window: 1.0
design:
  for_any_order: true
verify:
  model: linear
  duration: 60.0
  sensing: {rate: 10, latency: 0.1}
  comms: {rate: 10, delay: 0.1}
