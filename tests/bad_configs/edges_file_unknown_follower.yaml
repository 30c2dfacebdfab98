# expect: edges_file
followers: [F1, F2, F3]
edges_file: ../data/edges/unknown_follower.csv
leader: [F1]
