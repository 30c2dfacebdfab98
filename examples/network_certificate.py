"""The table of docs/network.md ("Certifying for the network") (a few minutes on two cores).

    python examples/network_certificate.py

For each design of configs/paper_switching_remus100.yaml: ρ_net of the DESO law and of (101) on
the file's network, the mean-square ρ under its 5 % loss (stable loops), the four margins, the predicted
noise error (when the loop is stable) and verify's measured e_p (linear model, the file's scenario: noise,
loss, current, REMUS 100 limits), then the same with timestamped packets (verify.comms.extrapolate: true).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

import uuvsynth
from uuvsynth.certificate.network import network_certificate, network_margins
from uuvsynth.errors import SimulationError
from uuvsynth.lmi.channel import Gains
from uuvsynth.report.certification import margins_document

ROOT = Path(__file__).resolve().parents[1]


def fmt(x) -> str:
    """A margin for the table: a number to 3 digits, a word as it is."""
    return x if isinstance(x, str) else f"{x:.3g}"


def main() -> None:
    top = uuvsynth.load_topology(ROOT / "configs" / "paper_switching_remus100.yaml")
    graphs = uuvsynth.analyze(top).graphs
    lam = uuvsynth.analyze(top).lambda0
    designs = {name: uuvsynth.design(top, uuvsynth.override_design(top.design, **kw)).synthesis.gains
               for name, kw in {"the config's (paper-strict, γ = 0.01)": {}, "paper-strict, γ = 1": {"gamma": 1.0},
                                "α_o = 1, α_c = 0.25": {"paper_strict": False, "observer_decay": 1.0,
                                                        "controller_decay": 0.25},
                                "paper default": {"paper_strict": False, "gamma": 1.0}}.items()}
    K = np.array([-0.25, -1.0]) / lam
    designs["poles −0.2 / −0.5 1/s at λ0"] = Gains(np.array([0.6, 0.12, 0.008]) / lam, K, K)
    print("| design | packets | ρ_net (57) | ρ_net (101) | mean-square ρ (5 % loss) | delay / latency margin (s) "
          "| comms / sensing rate margin (Hz) | predicted e_p rms (m) | verify e_p, linear DESO (m) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, gains in designs.items():
        for extrapolate in (False, True):
            s = replace(top.verify, comms=replace(top.verify.comms, extrapolate=extrapolate), model="linear")
            net = network_certificate(top, graphs, gains, s)
            m = margins_document(network_margins(top, graphs, gains, s))
            pred = "—" if net.predicted is None else f"{net.predicted['e_p_rms']:.3g}"
            ms = "—" if net.mean_square_rho is None else f"{net.mean_square_rho:.4g}"
            try:
                v = uuvsynth.verify(top, gains, replace(s, baseline=False))
                e_p = f"{v.models[0].deso.e_p:.3g}"
            except SimulationError:
                e_p = "diverges"
            print(f"| {name} | {'timestamped' if extrapolate else 'as received'} | {net.deso.rho:.4g} | "
                  f"{net.baseline.rho:.4g} | {ms} | {fmt(m['delay'])} / {fmt(m['latency'])} | "
                  f"{fmt(m['comms_rate'])} / {fmt(m['sensing_rate'])} | {pred} | {e_p} |", flush=True)


if __name__ == "__main__":
    main()
