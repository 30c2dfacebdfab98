# expect: generate
followers: 10
generate: {graph: erdos-renyi, probability: 0.5, mean_degree: 3, pins: {every: 2}}
