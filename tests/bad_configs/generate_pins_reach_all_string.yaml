# expect: generate.pins.reach_all
followers: 10
generate: {graph: ring, pins: {every: 2, reach_all: "yes"}}
