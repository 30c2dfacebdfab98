# Ten vehicles in a line, three acoustic link sets that come and go in any order: each set alone
# leaves some vehicles unreached, any two leave some unreached, and all three together reach every
# vehicle (Assumption 3). Each set is held 0.5 s or 1 s; every block of at most 2.5 s must contain all
# three. The benchmark of a 10-follower, 3-mode any-order certificate.
schema: uuvsynth/topology/1
name: fleet10-three-modes
followers: 10
modes:
  A: {edges: [[1, 2], [2, 3], [3, 4]], leader: [1]}
  B: {edges: [[4, 5], [5, 6], [6, 7]], leader: [4]}
  C: {edges: [[7, 8], [8, 9], [9, 10], [1, 2]], leader: [7]}
schedule:
  sequence: [A, B, C]
  order: any
  dwell: [0.5, 1.0]
  window: 2.5
