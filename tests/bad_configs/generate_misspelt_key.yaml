# expect: generate.rnage
followers: 10
generate: {graph: random-geometric, rnage: 10, box: [100, 100], pins: {every: 2}}
