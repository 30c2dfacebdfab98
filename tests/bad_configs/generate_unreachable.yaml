# expect: generate.pins
followers: 40
generate: {graph: random-geometric, range: 1.0, box: [1000, 1000], seed: 0, pins: {every: 20}}
