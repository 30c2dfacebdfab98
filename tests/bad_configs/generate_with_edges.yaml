# expect: generate
followers: 4
edges: [[1, 2]]
generate: {graph: ring, pins: {every: 2}}
