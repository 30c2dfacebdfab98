# expect: generate.probability
followers: 10
generate: {graph: erdos-renyi, probability: 1.5, pins: {every: 2}}
