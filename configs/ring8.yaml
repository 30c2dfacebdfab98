# Eight followers on an acoustic ring, the leader pinning F1 only.
schema: uuvsynth/topology/1
name: ring8
followers: [F1, F2, F3, F4, F5, F6, F7, F8]
edges: [[F1, F2], [F2, F3], [F3, F4], [F4, F5], [F5, F6], [F6, F7], [F7, F8], [F8, F1]]
leader: [F1]
