# Our own switching set: six followers in two groups of three, linked by one relay vehicle (R).
# The acoustic modem alternates between a "near" mode (the leader pins A1, group A talks, group B
# is silent) and a "far" mode (the relay joins the groups, the leader pins B3). Neither mode alone
# reaches every follower; the union over one cycle does. Unequal dwell times per entry.
schema: uuvsynth/topology/1
name: relay-switching
followers: [A1, A2, A3, R, B1, B2]
modes:
  near:
    edges: [[A1, A2], [A2, A3], [A3, R]]
    leader: [A1]
  far:
    edges: [[R, B1], [B1, B2], [A3, R]]
    leader: [B2]
  quiet:
    edges: [[A1, A2], [B1, B2]]
    leader: [A1]
schedule:
  sequence: [near, far, quiet]
  dwell: [0.6, 0.6, 0.3]
  order: cyclic
design:
  # As for line6_formation.yaml: six followers, larger disturbances; α_o = 2 leaves e_p = 0.0508 m,
  # α_o = 2.5 gives 0.035 m (and ρ_obs drops from 0.87 to 0.17).
  observer_decay: 2.5
