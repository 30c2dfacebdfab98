"""Run the uuvsynth pipeline from Python: load, analyse, design, certify, map the dwell times.

    python examples/api_pipeline.py [configs/paper_switching.yaml]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import uuvsynth

path = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parents[1] / "configs" / "paper_switching.yaml")
top = uuvsynth.load_topology(path)

# Stages 2–3: graph matrices, spectra with their components, λ̄ and Assumption 3.
analysis = uuvsynth.analyze(top)
uuvsynth.check_assumptions(analysis)  # raises TopologyError with a one-line reason
for mode in analysis.modes:
    parts = "; ".join(f"{{{', '.join(c.names)}}}{'' if c.pinned else ' (unpinned)'}" for c in mode.components)
    print(f"mode {mode.name}: λ_min = {mode.lambda_min}, components {parts}")
print(f"λ0 = {analysis.lambda0:.6f} from mode {analysis.lambda0_mode}")

# Stage 4: the LMIs for the default decay rates, then a design with other settings.
d = uuvsynth.design(top)
print("L_s =", np.round(d.synthesis.L_s, 4), " K_s =", np.round(d.synthesis.K_s, 4))
strict = uuvsynth.design(top, uuvsynth.override_design(top.design, paper_strict=True))
print("paper-strict L_s =", np.round(strict.synthesis.L_s, 4), " K_s =", np.round(strict.synthesis.K_s, 4))

# Stage 5: the certificate, check by check.
cert = d.certificate
for check in cert.checks:
    print(f"  {'ok  ' if check.passed else 'FAIL'} {check.name}: {check.value:.4g} (limit {check.limit:g})")
print("certified:", cert.certified, cert.reasons)

# Where is this schedule stable? ρ of the one-period monodromy for a common dwell time.
if top.schedule is not None:
    m = uuvsynth.dwell_map(analysis, d.synthesis.L_s, d.synthesis.K_s, np.linspace(0.05, 3.0, 60))
    print("stable common dwell times (s):", [(round(a, 3), round(b, 3)) for a, b in m.stable])

# The gains file of SPEC B4, as a dict.
doc = uuvsynth.gains_document(d)
print("gains document keys:", list(doc))
