# expect: generate.box
followers: 10
generate: {graph: random-geometric, range: 10, box: [100], pins: {every: 2}}
