# A pitch disturbance far beyond what the vehicle can ride out: 60 rad/s² from 0.5 s. Before the
# DESO has estimated it, pitch passes 87° and the feedback linearisation becomes singular (exit 4).
schema: uuvsynth/topology/1
name: pitch-singularity
followers: [F1, F2, F3, F4]
edges: [[F1, F2], [F2, F3], [F3, F4]]
leader: [F1]
verify:
  model: nonlinear
  duration: 3.0
  dt: 0.002
  baseline: false
  disturbance:
    - {type: step, time: 0.5, value: [0, 0, 0, 60, 0]}
