"""report — sweeps and tuning: ``results.csv``, ``results.json``, the heat map, the table."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from ..io.output import fmt, plain
from ..study.sweep import RESULT_COLUMNS, SweepResult
from .gainsfile import gains_document, network_gains_document, order_gains_document


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # exact: the CSV of two runs compares byte for byte
    return str(value)


def results_csv(result: SweepResult) -> str:
    """One row per point: its parameters, certified or why not, pass rate with interval, quantiles."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    columns = ("index", *result.sweep.axes, *RESULT_COLUMNS)
    w.writerow(columns)
    for row in result.rows:
        w.writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue()


def results_document(result: SweepResult) -> dict:
    s = result.sweep
    return plain({"sweep": s.source, "topology": s.topology, "runs": s.runs, "axes": list(s.axes),
                  "points": len(s.points), "rows": list(result.rows)})


def results_text(result: SweepResult) -> str:
    s = result.sweep
    head = [f"{a.split('.')[-1]:>14s}" for a in s.axes]
    lines = [f"sweep {s.source}: {len(s.points)} points × {s.runs} runs on {s.topology} "
             f"({result.computed} computed, {result.reused} from the store)",
             "  " + "".join(head)
             + f"{'certified':>11s}{'pass rate':>11s}{'95 % CI':>15s}{'e_p median':>12s}{'e_p p95':>10s}"]
    for row in result.rows:
        ci = "" if row["ci_low"] is None else f"{100 * row['ci_low']:.0f}–{100 * row['ci_high']:.0f} %"
        rate = "" if row["pass_rate"] is None else f"{100 * row['pass_rate']:.0f} %"
        lines.append("  " + "".join(f"{fmt(row[a]) if isinstance(row[a], float) else str(row[a]):>14s}" for a in s.axes)
                     + f"{'yes' if row['certified'] else 'no':>11s}{rate:>11s}{ci:>15s}"
                     + f"{fmt(row['e_p_median']):>12s}{fmt(row['e_p_p95']):>10s}")
        if row["reason"]:
            lines.append(f"      {row['reason']}")
    return "\n".join(lines)


def write_heatmap(result: SweepResult, path: str | Path) -> Path:
    """Pass rate and median e_p over the first two axes (one axis: a single row)."""
    import numpy as np

    from .plots import require_matplotlib, save_figure

    plt = require_matplotlib()
    axes = result.sweep.axes
    xs = sorted({row[axes[0]] for row in result.rows})
    ys = sorted({row[axes[1]] for row in result.rows}) if len(axes) > 1 else [None]
    rate = np.full((len(ys), len(xs)), np.nan)
    e_p = np.full_like(rate, np.nan)
    for row in result.rows:  # later axes: the first point of each (x, y) cell is shown
        i = ys.index(row[axes[1]]) if len(axes) > 1 else 0
        j = xs.index(row[axes[0]])
        if math.isnan(rate[i, j]) and row["pass_rate"] is not None:
            rate[i, j], e_p[i, j] = row["pass_rate"], row["e_p_median"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, z, title, cmap in ((a, rate, "pass rate", "RdYlGn"), (b, e_p, "median e_p (m)", "viridis")):
        im = ax.imshow(z, origin="lower", cmap=cmap, aspect="auto", vmin=0.0 if z is rate else None,
                       vmax=1.0 if z is rate else None)
        ax.set_xticks(range(len(xs)), [fmt(x, 3) for x in xs])
        ax.set_yticks(range(len(ys)), [fmt(y, 3) if y is not None else "" for y in ys])
        ax.set_xlabel(axes[0])
        ax.set_ylabel(axes[1] if len(axes) > 1 else "")
        ax.set_title(title)
        for i in range(len(ys)):
            for j in range(len(xs)):
                if not math.isnan(z[i, j]):
                    ax.text(j, i, f"{100 * z[i, j]:.0f} %" if z is rate else fmt(z[i, j], 3), ha="center",
                            va="center", fontsize=8, color="black")
        fig.colorbar(im, ax=ax)
    fig.suptitle(f"{Path(result.sweep.source).name}: {result.sweep.runs} runs per point (blank: no design)")
    out = save_figure(fig, Path(path))
    plt.close(fig)
    return out


def _candidate(c) -> dict:
    search = c.for_network or c.for_any_order  # a search's gains: no decay rates of their own
    return {"for_network": c.for_network, "for_any_order": c.for_any_order,
            "observer_decay": None if search else c.observer_decay,
            "controller_decay": None if search else c.controller_decay,
            "gamma": None if search else c.gamma, "certified": c.row.get("certified"),
            "e_p_p95": c.row.get("e_p_p95"), "e_p_median": c.row.get("e_p_median"),
            "pass_rate": c.row.get("pass_rate"), "peak_force": c.row.get("peak_force"), "reason": c.row.get("reason")}


def tuning_document(t) -> dict:
    """The ``search`` record added to a tuned gains file."""
    return plain({"method": "coarse log-grid of the decay rates, then refinement around the best (uuvsynth.study.tune)",
                  "score": "95th percentile of e_p over the runs (certified candidates only)",
                  "runs": t.runs, "budget": t.budget, "evaluated": len(t.candidates),
                  "best": None if t.best is None else _candidate(t.best),
                  "frontier": [_candidate(c) for c in t.frontier],
                  "candidates": [_candidate(c) for c in t.candidates]})


def tuning_text(t, source: str) -> str:
    lines = [f"tune {source}: {len(t.candidates)} candidates × {t.runs} runs",
             f"  {'α_o':>8s}{'α_c':>8s}{'γ':>8s}{'certified':>11s}{'e_p p95':>10s}{'pass':>7s}{'peak force (N)':>16s}"]
    front = {id(c) for c in t.frontier}
    for c in sorted(t.candidates, key=lambda c: (c.score, c.force)):
        rate = c.row.get("pass_rate")
        mark = "  ← best" if c is t.best else ("  frontier" if id(c) in front else "")
        lmi = f"{fmt(c.observer_decay, 3):>8s}{fmt(c.controller_decay, 3):>8s}{fmt(c.gamma, 3):>8s}"
        name = "for_network" if c.for_network else "for_any_order" if c.for_any_order else lmi
        lines.append(f"  {name:>24s}"
                     f"{'yes' if c.row.get('certified') else 'no':>11s}{fmt(c.row.get('e_p_p95')):>10s}"
                     f"{'' if rate is None else f'{100 * rate:.0f} %':>7s}{fmt(c.row.get('peak_force')):>16s}{mark}")
    lines.append("  frontier (e_p p95 against peak force — what accuracy costs in thrust): "
                 + "; ".join(f"{fmt(c.row.get('e_p_p95'))} m at {fmt(c.row.get('peak_force'))} N" for c in t.frontier))
    return "\n".join(lines)


def tuned_gains_document(chosen, t) -> dict:
    """The gains file of ``tune``: the best candidate's design (a ``Design``, a ``NetworkDesign``
    whose search moves to ``network_search``, or an ``OrderDesign``, to ``order_search``) and the tuning
    search of ``t`` (a ``Tuning``)."""
    if t.best.for_network:
        doc = network_gains_document(chosen)
        return {**doc, "network_search": doc["search"], "search": tuning_document(t)}
    if t.best.for_any_order:
        doc = order_gains_document(chosen)
        return {**doc, "order_search": doc["search"], "search": tuning_document(t)}
    return {**gains_document(chosen), "search": tuning_document(t)}
