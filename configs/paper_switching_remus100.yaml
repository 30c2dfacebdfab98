# The paper's switching set (paper_switching.yaml) flown as real REMUS 100-class vehicles would fly
# it: relative positions sensed acoustically, estimates exchanged over an acoustic modem, the fins
# and propeller of a REMUS 100. See docs/verification.md, "Verifying for real vehicles". It fails, and
# says why: its network certificate (ρ_net 1.003 per 2 s: packets used as received) and verify (the fins).
# configs/paper_switching_realistic.yaml flies the same scenario with timestamped packets, gains designed
# for the network and fully actuated vehicles, and passes; examples/network_design/remus100.yaml shows
# that no gains the network keeps stable stay within these fins.
#
# Network, plausible for a small acoustic fleet: relative positions (USBL / two-way ranging) at
# 10 Hz with 2 cm (1σ) noise and 0.003 rad on the angles, 0.1 s old when used; estimates broadcast
# at 5 Hz, arriving 0.2 s later, 5 % of packets lost. Actuators: the REMUS 100 preset (Fossen's
# data at 1.5 m/s: about 67 N of thrust, 2–3 N and 1.6–2.3 N m from the fins, lags of 1 s and 0.1 s).
#
# Scenario that makes sense for those limits: a torpedo vehicle cannot move sideways at the paper's
# 0.3 m/s (its fins give 0.03 m/s² of sway), so the leader cruises straight ahead at 0.5 m/s, the
# followers keep a V formation 5–10 m behind it, start within 0.2 m of their slots, and feel a weak
# current (a few mm/s²). 120 s. Thresholds are operational ones for acoustic formation keeping.
schema: uuvsynth/topology/1
name: paper-switching-remus100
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
  # The lowest-bandwidth design of the method: no decay margin (paper-strict) and a small γ. Faster
  # observers amplify the sensing noise and go unstable on held, late estimates (docs/verification.md).
  paper_strict: true
  gamma: 0.01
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
  comms: {rate: 5, delay: 0.2, loss: 0.05}
  actuators: {preset: remus100}
  thresholds: {e_p: 0.5, e_v: 0.1, e_d: 0.05, baseline_ratio: 0, saturation_fraction: 0.25}
