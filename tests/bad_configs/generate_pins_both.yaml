# expect: generate.pins
followers: 10
generate: {graph: ring, pins: {every: 2, nearest: 2}}
