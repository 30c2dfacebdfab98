# 2,000 followers in a 500 m cube hearing each other within 70 m; two modes, each losing 30 % of the
# links independently (seeded), 1 % pinned; cyclic, 0.5 s per mode. Its certificate is the exact
# monodromy test without dense 6000 × 6000 matrices (modal transitions and Arnoldi).
schema: uuvsynth/topology/1
name: dropout-2000
followers: 2000
generate:
  graph: random-geometric
  range: 70.0
  box: [500, 500, 500]
  seed: 3
  pins: {every: 100, reach_all: true}   # and one in each cluster out of range of the rest
  modes: {count: 2, dropout: 0.3, dwell: 0.5, order: cyclic}
