# expect: generate.modes.count
followers: 10
generate: {graph: ring, pins: {every: 2}, modes: {count: 1, dwell: 0.5}}
