# The paper's modes G1 and G2 alone, 0.5 s each. G1 reaches every follower on its own, G2 leaves
# F3 and F4 out; with the paper's gains the one-period monodromy exceeds 1: the loop diverges.
schema: uuvsynth/topology/1
name: paper-g1-g2
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2], [F2, F3], [F3, F4]], leader: [F1]}
  G2: {edges: [[F1, F2]], leader: [F1]}
schedule:
  sequence: [G1, G2]
  dwell: 0.5
