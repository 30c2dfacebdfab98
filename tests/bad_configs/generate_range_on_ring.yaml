# expect: generate.range
followers: 10
generate: {graph: ring, range: 10, pins: {every: 2}}
