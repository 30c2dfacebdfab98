# expect: generate.graph
followers: 10
generate: {graph: torus, pins: {every: 2}}
