# expect: line 4
followers: [F1, F2]
edges: [[F1, F2]]
edges: [[F2, F1]]
leader: [F1]
