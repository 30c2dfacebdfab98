# The paper's switching set (Section 4, Figure 3): four followers, four modes visited cyclically,
# 0.5 s each. No single mode reaches every follower from the leader in the same way, but the union
# over one cycle does (Assumption 3); λ̄ = 0.120615 comes from G1.
schema: uuvsynth/topology/1
name: paper-switching
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2], [F2, F3], [F3, F4]], leader: [F1]}
  G2: {edges: [[F1, F2]], leader: [F1]}
  G3: {edges: [[F3, F1], [F1, F2], [F3, F4]], leader: [F3]}
  G4: {edges: [[F3, F4], [F1, F2]], leader: [F4]}
schedule:
  sequence: [G1, G2, G3, G4]
  dwell: 0.5
  order: cyclic
