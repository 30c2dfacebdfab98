# A ring of 10,000 followers, every 10th one pinned: λ0 ≈ 0.0522, one component of 10,000 (designs in ~1.5 s).
schema: uuvsynth/topology/1
name: ring-10000
followers: 10000
generate:
  graph: ring
  pins: {every: 10}
