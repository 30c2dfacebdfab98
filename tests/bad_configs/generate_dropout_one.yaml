# expect: generate.modes.dropout
followers: 10
generate: {graph: ring, pins: {every: 2}, modes: {count: 2, dropout: 1.0, dwell: 0.5}}
