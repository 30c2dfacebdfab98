# expect: followers[2]
followers: [F1, F2, F1]
edges: [[F1, F2]]
leader: [F1]
