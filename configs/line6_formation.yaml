# A line of six followers holding an echelon formation behind the leader (offsets r_i, SPEC A5).
# The offsets do not change the error dynamics, so the gains are those of the plain line.
schema: uuvsynth/topology/1
name: line6-formation
followers: [F1, F2, F3, F4, F5, F6]
edges: [[F1, F2], [F2, F3], [F3, F4], [F4, F5], [F5, F6]]
leader: [F1]
formation:            # [x, y, z, theta, psi] in m and rad, earth frame
  F1: [-5, 5, 0, 0, 0]
  F2: [-10, 10, 0, 0, 0]
  F3: [-15, 15, 0, 0, 0]
  F4: [-5, -5, 0, 0, 0]
  F5: [-10, -10, 0, 0, 0]
  F6: [-15, -15, 0, 0, 0]
design:
  # Six followers feel the paper disturbance up to s_6 = 2.25 times; with the default α_o = 2 the
  # slow sinusoid leaves e_p = 0.0505 m (threshold 0.05). A faster observer meets it: 0.037 m.
  observer_decay: 2.5
