# expect: edges_file
followers: [F1, F2, F3]
edges_file: ../data/edges/nowhere.csv
leader: [F1]
