"""Measure the tables of docs/verification.md ("Verifying for real vehicles") (about 5 minutes on two cores).

    python examples/realistic_water.py [--quick]

1. Sensing: e_p of the paper's switching set (linear model, DESO, idealised comms and thrust) over
   a grid of sampling rate × noise, for the paper's default gains, a slower observer (α_o = 1) and
   the paper-strict gains.
2. Communication: the same over broadcast rate × delay (sensing ideal).
3. The realistic config (configs/paper_switching_remus100.yaml) for several designs.
4. Model mismatch (true C, D, g = factor × nominal) on the nonlinear vehicle, unlimited and with
   the REMUS 100 actuators, on the paper's scenario and on the realistic one with an ideal network.

Every number is printed by the code as run here; `--quick` uses a coarser grid.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import uuvsynth
from uuvsynth.errors import SimulationError
from uuvsynth.io.scenario import ActuatorSettings, CommsSettings, SensingSettings

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = {"default (α_o = 2)": {}, "α_o = 1": {"observer_decay": 1.0}, "paper-strict": {"paper_strict": True}}


def e_p(top, gains, settings, model="linear") -> str:
    """DESO e_p with ✓/✗ against the threshold, or how the run ended."""
    try:
        v = uuvsynth.verify(top, gains, replace(settings, model=model, baseline=False))
    except SimulationError as exc:
        return "diverges" if "non-finite" in str(exc) else "pitch sing."
    m = v.models[0].deso
    if m.e_p > 1e3:
        return "diverges"
    return f"{m.e_p:.3g} {'✓' if m.e_p <= settings.thresholds.e_p else '✗'}"


def table(title, rows, cols, cell) -> None:
    print(f"\n**{title}**\n")
    print("| | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for label, row in rows:
        print(f"| {label} | " + " | ".join(cell(row, c) for c in cols) + " |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="coarser grids")
    args = ap.parse_args()
    paper = uuvsynth.load_topology(ROOT / "configs" / "paper_switching.yaml")
    designs = {name: uuvsynth.design(paper, uuvsynth.override_design(paper.design, **kw)).synthesis.gains
               for name, kw in DESIGNS.items()}
    rates = [None, 20.0, 10.0, 5.0, 2.0] if not args.quick else [None, 10.0, 2.0]
    noises = [0.0, 0.01, 0.02, 0.05, 0.1] if not args.quick else [0.0, 0.05]

    for name, gains in designs.items():
        def sensing(rate, noise):
            if rate is None and noise > 0:
                return "—"  # noise is drawn per sample: it needs a rate
            return e_p(paper, gains, replace(paper.verify, sensing=SensingSettings(rate=rate, noise=noise)))

        table(f"Sensing, {name}: e_p (m) of the DESO, paper scenario, linear model",
              [(f"{n * 100:g} cm", n) for n in noises], [("continuous" if r is None else f"{r:g} Hz") for r in rates],
              lambda n, c: sensing(None if c == "continuous" else float(c.split()[0]), n))

    delays = [0.0, 0.05, 0.1, 0.3] if not args.quick else [0.0, 0.3]
    comm_rates = [None, 50.0, 10.0, 5.0, 2.0] if not args.quick else [None, 10.0, 2.0]
    for name, gains in designs.items():
        def comms(rate, delay):
            if rate is None and delay == 0:
                return e_p(paper, gains, paper.verify)
            return e_p(paper, gains, replace(paper.verify, comms=CommsSettings(rate=rate, delay=delay)))

        table(f"Communication, {name}: e_p (m) of the DESO, paper scenario, linear model",
              [(f"delay {d:g} s", d) for d in delays],
              [("continuous" if r is None else f"{r:g} Hz") for r in comm_rates],
              lambda d, c: comms(None if c == "continuous" else float(c.split()[0]), d))

    real = uuvsynth.load_topology(ROOT / "configs" / "paper_switching_remus100.yaml")
    print("\n**The realistic config, by design** (both models; DESO and comparison law e_p in m, saturation)\n")
    print("| design | L_s | linear DESO | linear (101) | nonlinear DESO | nonlinear (101) "
          "| saturated (nonlinear DESO) |")
    print("|---|---|---|---|---|---|---|")
    for name, kw in {"the config's (paper-strict, γ = 0.01)": {}, "paper-strict, γ = 1": {"gamma": 1.0},
                     "α_o = 1, α_c = 0.25": {"paper_strict": False, "observer_decay": 1.0, "controller_decay": 0.25},
                     "paper default": {"paper_strict": False, "gamma": 1.0}}.items():
        d = uuvsynth.design(real, uuvsynth.override_design(real.design, **kw))
        try:
            v = uuvsynth.verify(real, d.synthesis.gains)
            lin, non = v.models
            cells = [f"{lin.deso.e_p:.3g}", f"{lin.baseline.e_p:.3g}", f"{non.deso.e_p:.3g}", f"{non.baseline.e_p:.3g}",
                     f"{100 * non.deso.saturation_fraction:.0f} %"]
        except SimulationError as exc:
            cells = [f"simulation failure: {str(exc).split(':')[-1].strip()[:40]}"] + [""] * 4
        L = ", ".join(f"{x:.3g}" for x in d.synthesis.L_s)
        print(f"| {name} | [{L}] | " + " | ".join(cells) + " |", flush=True)

    factors = [0.75, 0.9, 1.0, 1.25, 1.5, 2.0, 3.0] if not args.quick else [0.75, 1.0, 2.0]
    ideal_real = replace(real.verify, sensing=SensingSettings(), comms=CommsSettings())
    real_gains = uuvsynth.design(real).synthesis.gains
    cases = {
        "paper scenario, unlimited": (paper, designs["default (α_o = 2)"], paper.verify),
        "paper scenario, REMUS 100": (paper, designs["default (α_o = 2)"],
                                      replace(paper.verify, actuators=ActuatorSettings(preset="remus100"))),
        "realistic scenario, ideal network, unlimited": (real, real_gains,
                                                         replace(ideal_real, actuators=ActuatorSettings())),
        "realistic scenario, ideal network, REMUS 100": (real, real_gains, ideal_real),
    }
    table("Model mismatch: nonlinear DESO e_p (m) with true C, D, g = factor × nominal",
          list(cases.items()), [f"×{f:g}" for f in factors],
          lambda case, c: e_p(case[0], case[1], replace(case[2], uncertainty=float(c[1:])), model="nonlinear"))


if __name__ == "__main__":
    main()
