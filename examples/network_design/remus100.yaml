# The scenario of configs/paper_switching_realistic.yaml — the same network with timestamped packets,
# gains designed for it (design.for_network) — flown by REMUS 100-class torpedo vehicles
# (actuators: {preset: remus100}). An honest failing example: `uuvsynth design` exits 1 and names the
# reason, the sway (and heave) authority of the fins:
#   no certified gains keep the peak input within the actuators' limit: the best reaches 1.5× the
#   limit on sway (Y: ...)
# A torpedo vehicle sways only through its rudder (0.03 m/s² here); the paper's 5-DOF model, and this
# scenario's manoeuvres, need a fully actuated vehicle. See docs/designing-for-the-network.md.
schema: uuvsynth/topology/1
name: paper-switching-remus100-for-network
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2], [F2, F3], [F3, F4]], leader: [F1]}
  G2: {edges: [[F1, F2]], leader: [F1]}
  G3: {edges: [[F3, F1], [F1, F2], [F3, F4]], leader: [F3]}
  G4: {edges: [[F3, F4], [F1, F2]], leader: [F4]}
schedule:
  sequence: [G1, G2, G3, G4]
  dwell: 0.5
  order: cyclic
formation:            # [x, y, z, theta, psi] behind the leader, m and rad
  F1: [-5, 5, 0, 0, 0]
  F2: [-5, -5, 0, 0, 0]
  F3: [-10, 10, 0, 0, 0]
  F4: [-10, -10, 0, 0, 0]
design:
  for_network: true
  budget: 120
verify:
  model: both
  duration: 120.0
  dt: 0.002
  leader: {start: [0, 0, 20, 0, 0], velocity: [0.5, 0, 0, 0, 0]}
  start: {spread: 0.2, yaw: 0.05}
  disturbance:
    - {type: constant, value: [0.005, 0.003, 0.001, 0, 0]}
    - {type: sinusoid, value: [0.002, 0.002, 0.0005, 0, 0], frequency: 0.1}
  sensing: {rate: 10, noise: 0.02, angle_noise: 0.003, latency: 0.1}
  comms: {rate: 5, delay: 0.2, loss: 0.05, extrapolate: true}
  actuators: {preset: remus100}
  thresholds: {e_p: 0.5, e_v: 0.1, e_d: 0.05, baseline_ratio: 0, saturation_fraction: 0.25}
