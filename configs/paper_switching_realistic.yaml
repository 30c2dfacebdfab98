# The paper's switching set on a realistic acoustic network, flown by fully actuated vehicles with
# gains designed for that network. It passes `uuvsynth verify` — docs/designing-for-the-network.md.
#
# Network, plausible for a small acoustic fleet: relative positions (USBL / two-way ranging) at
# 10 Hz with 2 cm (1σ) noise and 0.003 rad on the angles, 0.1 s old when used; estimates broadcast
# at 5 Hz, arriving 0.2 s later, 5 % of packets lost, each packet timestamped so the receiver
# predicts it to the present (comms.extrapolate). Actuators: the BlueROV2 Heavy preset (vectored
# 8-thruster allocation, T200 thrusters at 16 V: about 50 N in surge and sway, 62 N in heave); the
# preset bounds the paper's vehicle by that craft's thrust authority.
#
# Scenario, the same as configs/paper_switching_remus100.yaml (which keeps the REMUS 100 fins and
# fails for want of sway and heave authority): the leader cruises ahead at 0.5 m/s, the followers
# keep a V formation 5–10 m behind it, start within 0.2 m of their slots, and feel a weak current
# (a few mm/s², part of it varying over 63 s). 120 s.
#
# The gains come from design.for_network: the search for gains the network certificate accepts
# with the least predicted e_p. `uuvsynth design` runs it (about 20 s on the two-core machine);
# configs/paper_switching_realistic.gains.json holds its result, so
#   uuvsynth verify configs/paper_switching_realistic.yaml --gains configs/paper_switching_realistic.gains.json --runs 50
# checks the shipped gains without searching again.
schema: uuvsynth/topology/1
name: paper-switching-realistic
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
  budget: 600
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
  actuators: {preset: bluerov2-heavy}
  min_pass_rate: 0.95   # with --runs N: the share of seeded realisations that must pass
  # What the design achieves (50 seeds, both models: e_p median 0.055 m, p95 0.090 m; e_v p95 0.026 m/s;
  # e_d ≤ 0.0014; saturated ≤ 0.4 % of a run), not the 0.5 m an operator would accept.
  thresholds: {e_p: 0.1, e_v: 0.05, e_d: 0.005, baseline_ratio: 0, saturation_fraction: 0.02}
