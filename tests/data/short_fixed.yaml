# Short-horizon variant of paper_fixed.yaml for the test suite: 10 s, dt = 2 ms, a constant
# disturbance (no 15 s step inside the horizon), so a matched plant settles within the run.
schema: uuvsynth/topology/1
name: short-fixed
followers: [F1, F2, F3, F4]
modes:
  G1: {edges: [[F1, F2], [F2, F3], [F3, F4]], leader: [F1]}
verify:
  duration: 10.0
  dt: 0.002
  disturbance:
    - {type: constant, value: [0.2, 0.15, 0.1, 0.02, 0.02]}
