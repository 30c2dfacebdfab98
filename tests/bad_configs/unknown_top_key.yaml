# expect: follwers
follwers: [F1, F2]
edges: [[F1, F2]]
leader: [F1]
