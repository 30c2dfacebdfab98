# expect: generate.pins[1]
followers: 10
generate: {graph: ring, pins: [1, 11]}
