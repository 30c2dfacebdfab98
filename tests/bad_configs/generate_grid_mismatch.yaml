# expect: generate.rows
followers: 10
generate: {graph: grid, rows: 3, cols: 3, pins: {every: 2}}
