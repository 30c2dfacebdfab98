# expect: generate
followers: 10
generate: {graph: ring}
