# expect: edges[1]
followers: [F1, F2, F3, F4]
edges: [[F1, F2, 1.0], [F2, F1, 2.0], [F2, F3], [F3, F4]]
leader: [F1]
