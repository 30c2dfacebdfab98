# expect: formation.F2
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
formation: {F2: [1, 2, 3]}
