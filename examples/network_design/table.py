"""The table of docs/designing-for-the-network.md: the paper's designs against design.for_network.

    python examples/network_design/table.py [--runs N]

For the realistic network (configs/paper_switching_realistic.yaml) and the harsher one
(harsh_network.yaml), each
design: ρ_net per hyper-period, the delay and broadcast-rate margins, the predicted e_p (noise RMS
of the periodic Lyapunov prediction + the noise-free linear run's worst over its second half, as
the search scores it; "—" when
ρ_net ≥ 1), then N seeded realisations of the file's scenario on both models (noise, 5 % loss,
current, BlueROV2 Heavy limits): e_p median and p95 (worst model), the peak force |X|, |Y|, |Z| of
the vehicle model and the largest saturated fraction of the run (a design with ρ_net ≥ 1: one
run, which diverges). Tens of minutes on two cores; the for_network gains are read from the
``*.gains.json`` beside each file when present (``uuvsynth design FILE -o FILE.gains.json``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import uuvsynth
from uuvsynth.certificate.network import network_certificate, network_margins
from uuvsynth.errors import SimulationError
from uuvsynth.io.yamlio import read_yaml
from uuvsynth.report.certification import margins_document
from uuvsynth.study.gains import read_gains
from uuvsynth.study.netdesign import _quiet, _run, design_for_network

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def monte_carlo(top, gains, runs: int) -> tuple[str, str, str, str]:
    e_p, force, sat = [], [], []
    for k in range(runs):
        try:
            v = uuvsynth.verify(top, gains, top.verify.realisation(top.verify.seed + k))
        except SimulationError:
            e_p.append(np.inf)
            continue
        deso = [m.deso for m in v.models]
        e_p.append(max(m.e_p for m in deso))
        force += [max(m.peak_tau[:3]) for m in deso if m.peak_tau is not None]
        sat += [m.saturation_fraction for m in deso]
    e = np.array(e_p)
    def f(x):
        return "diverges" if not np.isfinite(x) else f"{x:.3g}"
    return (f(np.median(e)), f(np.quantile(e, 0.95)), f"{max(force):.3g}" if force else "—",
            f"{100 * max(sat):.0f} %" if sat else "—")


def row(name: str, top, graphs, gains, runs: int) -> str:
    net = network_certificate(top, graphs, gains)
    m = margins_document(network_margins(top, graphs, gains))
    def fmt(x):
        return x if isinstance(x, str) else f"{x:.3g}"
    predicted = "—"
    if net.certified:
        noise = net.predicted["e_p_rms"] if net.predicted else 0.0
        predicted = f"{noise + _run(top, graphs, gains, _quiet(top))[0]:.3g}"
    mc = monte_carlo(top, gains, runs if net.certified else 1)  # a diverging loop: one run shows it
    return (f"| {name} | {net.deso.rho:.4g} per {net.period:g} s | {fmt(m['delay'])} / {fmt(m['comms_rate'])} | "
            f"{predicted} | {mc[0]} | {mc[1]} | {mc[2]} | {mc[3]} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("files", nargs="*", default=[str(ROOT / "configs" / "paper_switching_realistic.yaml"),
                                                 str(HERE / "harsh_network.yaml")])
    args = ap.parse_args()
    runs = args.runs
    print(f"| design | ρ_net | delay (s) / broadcast-rate (Hz) margin | predicted e_p (m) | MC e_p median (m) "
          f"| MC e_p p95 (m) | peak force (N) | saturated |  ({runs} runs, both models)")
    print("|---|---|---|---|---|---|---|---|")
    for file in args.files:
        top = uuvsynth.load_topology(file)
        analysis = uuvsynth.analyze(top)
        print(f"| **{Path(file).name}** | | | | | | | |")
        for name, kw in {"paper default (α_o = 2, α_c = 0.5, γ = 1)": {"paper_strict": False, "gamma": 1.0},
                         "paper-strict, γ = 0.01": {"paper_strict": True, "gamma": 0.01}}.items():
            d = uuvsynth.design(top, uuvsynth.override_design(top.design, for_network=False, **kw))
            print(row(name, top, analysis.graphs, d.gains, runs), flush=True)
        saved = Path(file).with_suffix(".gains.json")  # `uuvsynth design FILE -o` (minutes under load)
        if saved.exists():
            gains, chosen = read_gains(saved).deployed.gains, read_yaml(saved)[0]["search"]["chosen"]
            what = f"{chosen['family']}: a = {chosen['observer_pole']:.3g}, c = {chosen['controller_pole']:.3g}"
        else:
            start = time.perf_counter()
            d = design_for_network(top, analysis)
            gains, c = d.gains, d.chosen
            what = ", ".join(f"{k} {v:.3g}" for k, v in c.params.items()) + f"; {time.perf_counter() - start:.0f} s"
        print(row(f"for_network ({what})", top, analysis.graphs, gains, runs), flush=True)


if __name__ == "__main__":
    main()
