# SPEC A7.4 in two followers: joint connectivity does not guarantee convergence.
#
# Mode A: the leader pins follower 1; follower 2 hears nobody.   Mode B: 1 and 2 talk; no leader.
# No mode reaches both followers, their union does (Assumption 3 holds), and the gains certify
# for every positive eigenvalue of every mode. Yet with 0.5 s per mode the estimation error grows:
# ρ(Φ_obs) > 1. `uuvsynth design` reports "not certified" (exit 1); `uuvsynth analyze --dwell-map`
# shows the dwell times at which this schedule is stable.
schema: uuvsynth/topology/1
name: a74-counterexample
followers: [1, 2]
modes:
  A: {leader: [1]}
  B: {edges: [[1, 2]]}
schedule:
  sequence: [A, B]
  dwell: 0.5
  order: cyclic
