# expect: leader
followers: 10
leader: [1]
generate: {graph: ring, pins: {every: 2}}
