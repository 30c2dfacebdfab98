# expect: schema
schema: uuvsynth/topology/2
followers: [F1, F2, F3, F4]
edges: [[F1, F2]]
leader: [F1]
