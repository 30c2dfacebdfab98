# expect: followers
followers: 0
edges: []
leader: []
