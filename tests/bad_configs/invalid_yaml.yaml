# expect: line 3
followers: [F1, F2
edges: [[F1, F2]]
