# expect: generate.pins.nearest
followers: 10
generate: {graph: ring, pins: {nearest: 2}}
