# Mode G1 of the paper's switching set as a fixed topology: the line F1–F2–F3–F4 with the leader
# pinning F1 (Assumption 2 holds; λ_min(H) = 0.120615).
schema: uuvsynth/topology/1
name: paper-fixed
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2], [F2, F3], [F3, F4]], leader: [F1]}
