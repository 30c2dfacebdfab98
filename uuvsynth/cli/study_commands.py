"""cli — the commands of the studies: ``whatif``, ``verify``, ``sweep`` and ``tune``.

Each parses its options, calls the library and prints what the report stage formats; the exit
code is the result's (SPEC B3). Long runs show a progress bar on a terminal.
"""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import ConfigError
from ..io.config import load_topology
from ..io.scenario import OPTION_PATHS, override_verify
from .base import check_workers, echo_json, guarded, progress, warn
from .options import executor_options, gains_option, json_option, scenario_options, with_flags


def _analysed(top):
    """The topology's analysis, its assumption checked (exit 2 when it fails)."""
    from ..graph.spectra import analyze, check_assumptions

    analysis = analyze(top)
    check_assumptions(analysis)
    return analysis


@click.command(epilog="""\b
Examples:
  uuvsynth whatif configs/paper_switching.yaml                 # gains designed now, every single failure
  uuvsynth whatif configs/ring8.yaml --gains ring8.gains.yaml --pairs --json
  uuvsynth whatif configs/paper_fixed.yaml || echo "not N-1 secure"   # CI: exit 1 when a failure breaks it
  uuvsynth whatif examples/ring6_two_pinned.yaml --redesign    # redesign after each failure: securable?""")
@click.argument("topology", type=click.Path(dir_okay=False))
@gains_option("The deployed gains (any gains file). Default: design them for TOPOLOGY now.")
@click.option("--redesign", is_flag=True,
              help="Design new gains for every degraded topology instead (file's design settings): is TOPOLOGY "
                   "N-1 securable by redesign? Not with --gains.")
@click.option("--pairs", is_flag=True, help="Also double failures (all up to 2000 pairs, a seeded sample beyond).")
@json_option()
@guarded
def whatif(topology, gains_path, redesign, pairs, as_json):
    """Every single link, pin and vehicle loss of TOPOLOGY, re-certified and ranked by severity.

    For each loss: λ0 after it, whether the leader still reaches every follower (the unreachable
    ones named), whether the gains still certify, and the achieved decay rates or monodromy radii.
    Exit 0 when every single failure keeps the certificate (N-1 secure), 1 otherwise.

    With --redesign each degraded topology gets its own design (one LMI solve per distinct λ0) and
    its certificate: exit 0 when every single failure has a certified design (N-1 securable by
    redesign), 1 otherwise, naming those whose leader no longer reaches everyone (no gains can
    help), whose LMIs are infeasible, or whose design is not certified.
    """
    from ..report.whatif import whatif_document, whatif_text
    from ..study.gains import obtain_gains
    from ..study.whatif import what_if, what_if_redesign

    if redesign and gains_path:
        raise click.UsageError("--redesign designs new gains for each failure and --gains tests given ones: "
                               "use one or the other")
    top = load_topology(topology)
    analysis = _analysed(top)
    if redesign:
        w = what_if_redesign(top, pairs=pairs)
    else:
        deployed = obtain_gains(top, gains_path, source="designed now for the nominal topology").deployed
        w = what_if(top, deployed, pairs=pairs)
    if as_json:
        echo_json(whatif_document(w, analysis.lambda0))
    else:
        click.echo(whatif_text(w, analysis.lambda0))
    return w.exit_code


@click.command(epilog="""\b
Examples:
  uuvsynth verify configs/paper_switching.yaml
  uuvsynth verify configs/paper_switching.yaml --gains paper_switching.gains.yaml --plots plots/
  uuvsynth verify configs/paper_switching.yaml --sensing-rate 10 --noise 0.05 --delay 0.3 --loss 0.1
  uuvsynth verify configs/paper_switching_remus100.yaml --actuators none      # acoustic network, unlimited thrust
  uuvsynth verify configs/paper_switching_realistic.yaml --gains configs/paper_switching_realistic.gains.json --runs 50
  uuvsynth verify configs/ring8.yaml --model linear --duration 10 --json
  uuvsynth verify configs/paper_fixed.yaml --uncertainty 3 --no-baseline --save run.npz""")
@click.argument("topology", type=click.Path(dir_okay=False))
@gains_option("Gains file from `uuvsynth design` (refused if designed for another topology file). "
              "Default: design the gains now.")
@scenario_options
@click.option("--plots", "plots_dir", type=click.Path(file_okay=False), help="Write the PNG figures here (plot extra).")
@click.option("--save", type=click.Path(dir_okay=False), help="Write every trajectory to this NPZ file.")
@json_option()
@guarded
def verify(topology, gains_path, scenario, plots_dir, save, as_json):
    """Simulate the fleet in closed loop and check the metrics against the thresholds.

    Impairments (sampled noisy sensing, delayed lossy comms, actuator limits) come from the file's
    verify: section; the options override it. Exit 0 when every check passes, 1 when one fails, 4
    when a simulation breaks down.
    """
    from ..study.gains import flown_verdict, obtain_gains

    top = load_topology(topology)
    settings = with_flags(override_verify, top.verify, scenario, OPTION_PATHS)
    analysis = _analysed(top)
    obtained = obtain_gains(top, gains_path, analysis=analysis, same_topology=True)
    warn(*obtained.warnings)
    verdict = flown_verdict(top, analysis, obtained, settings)
    if plots_dir:
        from ..report.plots import require_matplotlib  # only with --plots: matplotlib is an optional extra

        require_matplotlib()  # fail on a missing matplotlib before a long simulation, not after
    if settings.runs > 1:
        if plots_dir or save:
            raise ConfigError("--plots and --save record one run: replay a seed with --seed S --runs 1")
        return _monte_carlo(top, analysis, obtained, settings, verdict, as_json)
    return _one_run(top, analysis, obtained, settings, verdict, plots_dir, save, as_json)


def _monte_carlo(top, analysis, obtained, settings, verdict, as_json: bool) -> int:
    """``verify --runs N``: N seeded realisations and their statistics."""
    from ..certificate.anyorder import witness_cycle
    from ..report.verification import monte_carlo_text, monte_carlo_verification_document
    from ..study.montecarlo import monte_carlo

    worst = obtained.any_order.worst if obtained.any_order is not None else None
    worst = None if worst is None else witness_cycle(worst)
    with progress(f"{settings.runs} runs") as bar:
        mc = monte_carlo(top, obtained.gains, settings, graphs=analysis.graphs, progress=bar, worst=worst)
    if as_json:
        echo_json(monte_carlo_verification_document(mc, obtained.origin, verdict.certified, verdict.network,
                                                    tuple(m.name for m in top.modes)))
    else:
        click.echo(monte_carlo_text(mc, top, obtained.origin, verdict.certified, verdict.network, obtained.any_order))
    return mc.exit_code


def _one_run(top, analysis, obtained, settings, verdict, plots_dir, save, as_json: bool) -> int:
    """``verify``: one run, with its figures and trajectories when asked."""
    from ..certificate.anyorder import witness_cycle
    from ..io.output import write_atomic
    from ..report import verification as report
    from ..study.verification import verify as run_verify

    worst = obtained.any_order.worst if obtained.any_order is not None else None
    with progress("simulating") as bar:
        v = run_verify(top, obtained.gains, settings, graphs=analysis.graphs, progress=bar,
                       record=bool(plots_dir or save), worst=None if worst is None else witness_cycle(worst))
    if save:
        write_atomic(save, report.trajectories_npz(v, top))
    if plots_dir:
        from ..certificate.checks import schedule_dwell_map
        from ..report.plots import write_plots

        g = obtained.gains
        m = None if top.schedule is None else schedule_dwell_map(analysis, g.L_s, g.K_s)  # a figure, not a search
        paths = write_plots(v, top, plots_dir, m)
        click.echo(f"wrote {len(paths)} figures to {plots_dir}", err=True)
    if as_json:
        echo_json(report.verification_document(v, obtained.origin, verdict.certified, verdict.network, topology=top,
                                               any_order=obtained.any_order))
    else:
        click.echo(report.verification_text(v, top, obtained.origin, verdict.certified, verdict.network,
                                            obtained.any_order))
    return v.exit_code


@click.command(epilog="""\b
Examples:
  uuvsynth sweep examples/sweeps/noise_vs_decay.yaml -o noise_vs_decay/      # local cluster, a worker per core
  uuvsynth sweep examples/sweeps/noise_vs_decay.yaml --workers 1              # in this process, no Dask
  uuvsynth sweep study.yaml --scheduler tcp://10.0.0.5:8786                   # an existing Dask cluster""")
@click.argument("sweep_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False),
              help="Directory for results.csv, results.json, heatmap.png and the store (default: <sweep>-results).")
@executor_options
@guarded
def sweep(sweep_file, out_dir, scheduler, workers):
    """Design, certify and Monte-Carlo verify every point of a sweep file (resumable)."""
    from ..io.output import dumps, write_atomic
    from ..report.sweeps import results_csv, results_document, results_text, write_heatmap
    from ..study.sweep import load_sweep, run_sweep

    check_workers(workers)
    s = load_sweep(sweep_file)
    out = Path(out_dir or f"{Path(sweep_file).stem}-results")
    with progress(f"{len(s.points)} points") as bar:
        result = run_sweep(s, out, workers=workers, scheduler=scheduler, progress=bar)
    write_atomic(out / "results.csv", results_csv(result))
    write_atomic(out / "results.json", dumps(results_document(result)))
    try:
        write_heatmap(result, out / "heatmap.png")
        figure = ", heatmap.png"
    except ConfigError:  # no matplotlib: the table is the result, the figure is optional
        figure = " (no heat map: pip install 'uuvsynth[plot]')"
    click.echo(results_text(result))
    click.echo(f"wrote results.csv, results.json{figure} to {out}", err=True)
    return 0


@click.command(epilog="""\b
Examples:
  uuvsynth tune configs/paper_switching_remus100.yaml --runs 8 --budget 24 -o tuned.gains.yaml
  uuvsynth tune configs/paper_switching.yaml --workers 1 --budget 6""")
@click.argument("topology", type=click.Path(dir_okay=False))
@click.option("--runs", type=int, help="Monte-Carlo realisations per candidate (default: verify.runs, at least 8).")
@click.option("--budget", type=int, default=None, help="Candidates to evaluate at most (default 24).")
@click.option("-o", "--output", "out", type=click.Path(dir_okay=False),
              help="Gains file of the best design (default: <topology>.tuned.gains.yaml).")
@executor_options
@guarded
def tune(topology, runs, budget, out, scheduler, workers):
    """Search decay rates and γ for the certified design with the smallest p95 of e_p."""
    from ..io.output import dumps, write_atomic
    from ..io.yamlio import read_yaml
    from ..report.sweeps import tuned_gains_document, tuning_text
    from ..study.sweep import Executor
    from ..study.tune import tune_plan, tune_topology, tuned_design

    check_workers(workers)
    for name, value in (("--runs", runs), ("--budget", budget)):
        if value is not None and value < 1:
            raise ConfigError(f"{name}: must be >= 1, got {value}")
    top = load_topology(topology)
    doc, _ = read_yaml(topology)
    runs, budget = tune_plan(top, runs, budget)
    with progress(f"tuning ({budget} candidates × {runs} runs)") as bar, Executor(workers, scheduler) as ex:
        t = tune_topology(top, doc, runs, budget, executor=ex, progress=bar)
    if t.best is None:  # ran, but nothing certified: exit 1 (SPEC B3), no gains file
        click.echo(tuning_text(t, topology))
        click.echo(f"uuvsynth: {topology}: none of the {len(t.candidates)} candidates is certified with runs that do "
                   "not break down; nothing written; widen the search (--budget) or change the scenario", err=True)
        return 1
    path = out or f"{Path(topology).with_suffix('')}.tuned.gains.yaml"
    write_atomic(path, dumps(tuned_gains_document(tuned_design(t, doc, top), t), path))
    click.echo(tuning_text(t, topology))
    click.echo(f"best design written to {path}", err=True)
    return 0
