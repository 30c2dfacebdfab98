# Observer decay × sensing noise on the realistic paper fleet (configs/paper_switching_remus100.yaml):
# how fast may the DESO be before the acoustic noise it amplifies breaks the 0.5 m formation?
# `uuvsynth sweep examples/sweeps/noise_vs_decay.yaml -o noise_vs_decay/` (docs/sweeps.md).
schema: uuvsynth/sweep/1
topology: ../../configs/paper_switching_remus100.yaml
runs: 2                             # a few minutes on two cores; use 50+ before deciding
set:
  design.paper_strict: false        # the decay rates are what is swept
  design.controller_decay: 0.0       # as the file's paper-strict design
  verify.model: nonlinear           # the REMUS 100 model with its actuator limits
  verify.baseline: false
grid:
  design.observer_decay: [0.0, 0.03, 0.1, 0.3]
  verify.sensing.noise: [0.0, 0.02, 0.05, 0.1]
