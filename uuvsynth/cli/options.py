"""cli — the options the commands share, in groups: design and scenario overrides, gains, output, workers.

A group that overrides a section of the topology file hands its values to the command as one
dict of keywords for the library's ``override_*`` function (``design`` or ``scenario``), so a
command's signature names what it does, not every option it accepts.
"""

from __future__ import annotations

import functools

import click

from ..errors import ConfigError
from ..io.config import FORMULATIONS, OBJECTIVES, SOLVERS
from ..io.scenario import ACTUATOR_PRESETS, INTEGRATORS, MODELS

ONE_DOCUMENT = "Print one JSON document instead of text."


def flag(keyword: str) -> str:
    """The option of a library keyword: ``sensing_rate`` → ``--sensing-rate``."""
    return "--" + keyword.replace("_", "-")


def with_flags(override, settings, values: dict, paths: dict):
    """``override(settings, **values)`` (a library ``override_*``), its errors naming the options the user
    typed rather than the YAML paths (``paths``: keyword → path) they did not write."""
    try:
        return override(settings, **values)
    except ConfigError as exc:
        msg = str(exc)
        for key, value in values.items():
            if value is not None:
                msg = msg.replace(paths[key], flag(key))
        raise ConfigError(msg) from None


def _apply(fn, options):
    for option in reversed(options):
        fn = option(fn)
    return fn


def _collected(fn, names: tuple[str, ...], into: str, convert=None):
    """``fn`` called with the options ``names`` gathered in one dict keyword ``into`` (``convert``-ed)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        values = {name: kwargs.pop(name) for name in names}
        return fn(*args, **{into: convert(values) if convert else values}, **kwargs)

    return wrapper


DESIGN_OPTIONS = [
    click.option("--observer-decay", type=float, help="α_o, observer decay rate (1/s)."),
    click.option("--controller-decay", type=float, help="α_c, controller decay rate (1/s)."),
    click.option("--gamma", type=float, help="γ > 0 of (62)/(63)."),
    click.option("--paper-strict/--no-paper-strict", default=None, help="α_o = α_c = 0, as in the paper."),
    click.option("--objective", type=click.Choice(OBJECTIVES), help="min-gain (log det) or feasibility."),
    click.option("--formulation", type=click.Choice(FORMULATIONS),
                 help="Per-channel 3×3/2×2 LMIs or the paper's 15×15/10×10."),
    click.option("--solver", type=click.Choice(SOLVERS, case_sensitive=False), help="Conic solver."),
    click.option("--tolerance", type=float, help="Solver tolerance; the LMI margin is ten times it."),
    click.option("--for-network/--no-for-network", default=None,
                 help="Search gains certified for the file's network (verify.sensing, verify.comms)."),
    click.option("--for-any-order/--no-for-any-order", default=None,
                 help="Search gains certified for every order the schedule admits (schedule.order: any)."),
    click.option("--budget", type=float, help="Seconds the --for-network or --for-any-order search may take "
                                              "(default 60)."),
]
DESIGN_NAMES = ("observer_decay", "controller_decay", "gamma", "paper_strict", "objective", "formulation", "solver",
                "tolerance", "for_network", "for_any_order", "budget")


def design_options(fn):
    """Options that override the topology file's ``design:`` section, passed as ``design=`` (the
    keywords of :func:`uuvsynth.io.config.override_design`)."""
    def upper_solver(values: dict) -> dict:
        return {k: (v.upper() if k == "solver" and v else v) for k, v in values.items()}

    return _apply(_collected(fn, DESIGN_NAMES, "design", upper_solver), DESIGN_OPTIONS)


SIMULATION_OPTIONS = [
    click.option("--model", type=click.Choice(MODELS), help="Plant: double integrator, 5-DOF vehicle, or both."),
    click.option("--duration", type=float, help="Simulated time (s)."),
    click.option("--dt", type=float, help="Time grid (s): dwell times and disturbance steps must be multiples; "
                                          "the RK4 step of --integrator rk4."),
    click.option("--integrator", type=click.Choice(INTEGRATORS),
                 help="auto: RK4 with the step chosen from the closed-loop spectrum, or, when that is stiffer than "
                      "--dt allows, exact propagation (linear model) or RK4 sub-steps (default); rk4: RK4 at --dt."),
    click.option("--record-dt", type=float, help="Interval of the records the metrics and figures use (s)."),
    click.option("--seed", type=int,
                 help="Seed of the initial positions, noise, packet loss and random-order schedules."),
    click.option("--uncertainty", type=float, help="True C, D, g of the vehicle = factor × nominal."),
    click.option("--runs", type=int,
                 help="Seeded realisations (Monte-Carlo): seeds S, S+1, …; overrides verify.runs."),
]
NETWORK_OPTIONS = [
    click.option("--sensing-rate", type=float,
                 help="Relative-position sampling rate (Hz); overrides verify.sensing.rate."),
    click.option("--noise", type=float, help="1σ noise of each relative-position measurement on x, y, z (m)."),
    click.option("--delay", type=float, help="Transit time of the neighbours' estimates (s)."),
    click.option("--loss", type=float, help="Probability that a packet on a link is lost, in [0, 1)."),
]
PLANT_OPTIONS = [
    click.option("--actuators", type=click.Choice(("none",) + ACTUATOR_PRESETS),
                 help="Actuator limits: a preset, or none (unlimited thrust); overrides verify.actuators."),
    click.option("--no-baseline", is_flag=True, help="Skip the comparison law (101)."),
]
SCENARIO_NAMES = ("model", "duration", "dt", "integrator", "record_dt", "seed", "uncertainty", "runs",
                  "sensing_rate", "noise", "delay", "loss", "actuators", "no_baseline")


def scenario_options(fn):
    """Options that override the topology file's ``verify:`` section — simulation, network
    impairments, plant — passed as ``scenario=`` (the keywords of
    :func:`uuvsynth.io.scenario.override_verify`)."""
    def keywords(values: dict) -> dict:
        values["baseline"] = False if values.pop("no_baseline") else None
        return values

    return _apply(_collected(fn, SCENARIO_NAMES, "scenario", keywords),
                  SIMULATION_OPTIONS + NETWORK_OPTIONS + PLANT_OPTIONS)


def gains_option(help: str):
    """``--gains FILE`` (``gains_path``): a gains file from ``uuvsynth design``."""
    return click.option("--gains", "gains_path", type=click.Path(dir_okay=False), help=help)


def json_option(help: str = ONE_DOCUMENT):
    return click.option("--json", "as_json", is_flag=True, help=help)


def executor_options(fn):
    """Where the work runs: ``--scheduler`` (a Dask cluster) and ``--workers`` (local processes)."""
    return _apply(fn, [
        click.option("--scheduler", help="Address of a running Dask scheduler (tcp://HOST:PORT)."),
        click.option("--workers", type=int,
                     help="Local worker processes (default: one per core); 1 runs in this process."),
    ])
