# expect: edges[0][2]
followers: [F1, F2, F3, F4]
edges: [[F1, F2, 0], [F2, F3], [F3, F4]]
leader: [F1]
