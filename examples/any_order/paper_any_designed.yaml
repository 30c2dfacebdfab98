# The paper's switching set (configs/paper_switching.yaml) under every switching order its
# Assumption 3 admits: any mode may follow any other, each held 0.5 s, and the signal can be cut,
# at switching instants, into consecutive blocks of at most 1 s whose graphs jointly reach every follower.
# design.for_any_order searches gains certified for every one of those signals.
schema: uuvsynth/topology/1
name: paper-any-order-designed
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
