# A star around hub H with five spokes; the leader talks to two spokes (pinning weights 1 and 2).
schema: uuvsynth/topology/1
name: star-two-pinned
followers: [H, S1, S2, S3, S4, S5]
edges: [[H, S1], [H, S2], [H, S3], [H, S4], [H, S5]]
leader: {S1: 1.0, S3: 2.0}
