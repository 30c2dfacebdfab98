# expect: followers
followers: []
edges: []
leader: []
