# expect: formation.F9
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
formation: {F9: [1, 2, 3, 0, 0]}
