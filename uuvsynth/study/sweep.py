"""study — parameter sweeps: design + certify + Monte-Carlo verify at every point of a grid.

A sweep file names a topology file and the points to try, as dotted keys of the topology document::

    schema: uuvsynth/sweep/1
    topology: ../../configs/paper_switching_remus100.yaml     # relative to the sweep file
    runs: 8                                   # Monte-Carlo realisations per point
    set: {design.paper_strict: false}         # fixed changes, applied before every point
    grid:                                     # every combination, first axis slowest ...
      design.observer_decay: [0.5, 1, 2]
      verify.sensing.noise: [0.0, 0.05]
    # ... or a seeded random sample: each axis [low, high] (uniform) or {log: [low, high]}
    # random: {count: 20, seed: 0, axes: {design.observer_decay: {log: [0.1, 4]}}}

Every point is a pure function of (topology document, point, runs) — :func:`evaluate` — returning
plain data, so it runs the same in this process, on a local Dask cluster or on a remote one, and the
results do not depend on where or in which order points finish. A point whose document fails
validation or whose design fails is a row with its reason. Finished points are stored under the
output directory keyed by a hash of (topology document, point, runs, uuvsynth version): a killed
sweep, run again, computes only the missing points.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Callable

from .. import __version__
from ..errors import ConfigError, UuvsynthError
from ..io.config import DesignSettings, parse_topology
from ..io.scenario import (
    ActuatorSettings,
    CommsSettings,
    LeaderSettings,
    SensingSettings,
    StartSettings,
    Thresholds,
    VerifySettings,
)
from ..io.yamlio import Reader, read_yaml

SCHEMA = "uuvsynth/sweep/1"
METRIC_COLUMNS = tuple(f"{m}_{q}" for m in ("e_p", "e_v", "e_d") for q in ("median", "p95", "max"))
RESULT_COLUMNS = ("certified", "reason", "lambda0", "runs", "passed", "pass_rate", "ci_low", "ci_high",
                  *METRIC_COLUMNS, "worst_seed", "peak_force")


def _keys(prefix: str, cls, skip=()) -> list[str]:
    return [f"{prefix}.{f.name}" for f in fields(cls) if f.name not in skip]


_SECTIONS = {"sensing": SensingSettings, "comms": CommsSettings, "actuators": ActuatorSettings,
             "start": StartSettings, "leader": LeaderSettings, "thresholds": Thresholds}
KEYS = tuple(_keys("design", DesignSettings) + _keys("verify", VerifySettings, skip=tuple(_SECTIONS))
             + [k for name, cls in _SECTIONS.items() for k in _keys(f"verify.{name}", cls)]
             + ["schedule.dwell", "schedule.order"])


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file.

    Attributes
    ----------
    source : str
        The sweep file.
    topology : str
        The topology file it names.
    document : dict
        The topology document with ``set:`` applied (what every point starts from).
    runs : int
    axes : tuple of str
        Dotted keys, in file order.
    points : tuple of dict
        Each ``{dotted key: value}``.
    """

    source: str
    topology: str
    document: dict
    runs: int
    axes: tuple[str, ...]
    points: tuple[dict, ...]


def apply(doc: dict, point: dict) -> dict:
    """A deep copy of ``doc`` with each dotted key of ``point`` set (sections created as needed)."""
    out = copy.deepcopy(doc)
    for key, value in point.items():
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{key}: '{p}' is not a mapping in the topology file")
        node[leaf] = value
    return out


def _random_points(r: Reader, node: Any) -> tuple[tuple[str, ...], list[dict]]:
    import numpy as np

    spec = r.mapping(node, "random", ("count", "seed", "axes"), required=("count", "axes"))
    count = r.integer(spec["count"], "random.count", minimum=1)
    rng = np.random.default_rng(r.integer(spec.get("seed", 0), "random.seed"))
    axes = r.mapping(spec["axes"], "random.axes", KEYS)
    if not axes:
        raise r.fail("random.axes", "give at least one axis: a dotted key with [low, high] or {log: [low, high]}")
    draws = {}
    for key, rng_node in axes.items():
        path = f"random.axes.{key}"
        log = isinstance(rng_node, dict)
        if log:
            rng_node = r.mapping(rng_node, path, ("log",), required=("log",))["log"]
        low, high = r.vector(rng_node, path, length=2, minimum=0.0 if log else None, what="[low, high]")
        if not low < high:
            raise r.fail(path, f"need low < high, got [{low:g}, {high:g}]")
        u = rng.uniform(size=count)
        draws[key] = np.exp(np.log(low) + u * (np.log(high) - np.log(low))) if log else low + u * (high - low)
    return tuple(axes), [{k: float(draws[k][i]) for k in axes} for i in range(count)]


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file: keys, the topology file, and every axis value alone.

    Raises
    ------
    ConfigError
        One line naming the sweep file and the YAML path: unknown keys (with a "did you mean"),
        an empty grid, a value the topology file would reject.
    """
    doc, _ = read_yaml(path)
    r = Reader(str(path))
    top = r.mapping(doc, "", ("schema", "topology", "runs", "set", "grid", "random"), required=("topology",))
    if "schema" in top and top["schema"] != SCHEMA:
        raise r.fail("schema", f"expected '{SCHEMA}', got {top['schema']!r}")
    if ("grid" in top) == ("random" in top):
        raise r.fail("", "give one of 'grid' (every combination) and 'random' (a seeded sample)")
    if not isinstance(top["topology"], str):
        raise r.fail("topology", "expected the path of a topology file")
    topology = os.path.normpath(Path(path).parent / top["topology"])
    try:
        base, _ = read_yaml(topology)
    except ConfigError as exc:
        raise r.fail("topology", str(exc)) from None
    runs = r.integer(top.get("runs", 1), "runs", minimum=1)
    fixed = r.mapping(top.get("set", {}), "set", KEYS)
    base = apply(base, fixed)
    _check(r, base, topology, "set", {})
    if "grid" in top:
        grid = r.mapping(top["grid"], "grid", KEYS)
        if not grid:
            raise r.fail("grid", "empty: give at least one dotted key with a list of values")
        for key, values in grid.items():
            if not isinstance(values, list) or not values:
                raise r.fail(f"grid.{key}", "expected a non-empty list of values")
            for k, value in enumerate(values):
                _check(r, base, topology, f"grid.{key}[{k}]", {key: value})
        axes = tuple(grid)
        points = [dict(zip(axes, combo)) for combo in itertools.product(*(grid[k] for k in axes))]
    else:
        axes, points = _random_points(r, top["random"])
        for k, point in enumerate(points):
            _check(r, base, topology, f"random (point {k})", point)
    return Sweep(str(path), topology, base, runs, axes, tuple(points))


def _check(r: Reader, base: dict, topology: str, where: str, point: dict) -> None:
    try:
        parse_topology(apply(base, point), topology)
    except ConfigError as exc:
        raise r.fail(where, f"the topology file rejects it: {exc}") from None


def point_key(document: dict, point: dict, runs: int) -> str:
    """Hash of what a point's result depends on (the store's file name)."""
    text = json.dumps({"topology": document, "point": point, "runs": runs, "version": __version__},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def evaluate(document: dict, source: str, point: dict, runs: int) -> dict:
    """Design, certify and Monte-Carlo verify one point; plain data (a Dask task).

    Returns
    -------
    dict
        The ``RESULT_COLUMNS`` (``reason`` says why a point has no result: validation, design,
        assumption), plus ``peak_force`` for :mod:`uuvsynth.study.tune`.
    """
    from .design import design
    from .montecarlo import monte_carlo

    row: dict[str, Any] = {c: None for c in RESULT_COLUMNS}
    try:
        top = parse_topology(apply(document, point), source)
        d = design(top)
    except UuvsynthError as exc:
        return {**row, "certified": False, "reason": str(exc)}
    cert = d.certificate
    row.update(certified=cert.certified, lambda0=d.analysis.lambda0,
               reason="" if cert.certified else "; ".join(cert.reasons))
    mc = monte_carlo(top, d.gains, runs=runs, graphs=d.analysis.graphs)
    q = mc.quantiles()
    lo, hi = mc.ci95
    row.update(runs=mc.runs, passed=mc.passed, pass_rate=mc.pass_rate, ci_low=lo, ci_high=hi,
               worst_seed=mc.worst.seed, peak_force=mc.peak_force,
               **{f"{m}_{s}": q[m][s] for m in q for s in ("median", "p95", "max")})
    return row


# --------------------------------------------------------------------------------------------------
# Execution: in this process, or on Dask
# --------------------------------------------------------------------------------------------------


def _client(workers: int | None, scheduler: str | None):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("sweeps on several workers need Dask: pip install 'uuvsynth[sweep]' "
                          "(or run on one worker, in this process)") from None
    if scheduler:
        try:
            return Client(scheduler, timeout=10)
        except OSError as exc:
            raise ConfigError(f"scheduler {scheduler}: cannot connect ({exc})") from None
    import logging

    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    return Client(cluster)


class Executor:
    """Where tasks run: this process (``workers=1``, no scheduler: no Dask), a local Dask cluster of
    ``workers`` processes (one per core by default), or the scheduler at ``scheduler``. A context
    manager, so one cluster serves every round of a search.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        self.workers, self.scheduler, self.client = workers, scheduler, None

    def __enter__(self) -> "Executor":
        if not (self.workers == 1 and not self.scheduler):
            self.client = _client(self.workers, self.scheduler)
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            cluster = self.client.cluster
            self.client.close()
            if cluster is not None:
                cluster.close()

    def run(self, tasks: list[tuple], done: Callable[[int, dict], None]) -> None:
        """``evaluate(*task)`` for every task; ``done(index, row)`` as each finishes, in any order."""
        if self.client is None:
            for k, task in enumerate(tasks):
                done(k, evaluate(*task))
            return
        from dask.distributed import as_completed

        futures = [self.client.submit(evaluate, *task, key=f"uuvsynth-{k}-{point_key(task[0], task[2], task[3])}")
                   for k, task in enumerate(tasks)]
        index = {f.key: k for k, f in enumerate(futures)}
        for future in as_completed(futures):
            done(index[future.key], future.result())


@dataclass(frozen=True)
class SweepResult:
    """Rows in point order, with how many were computed now and how many came from the store."""

    sweep: Sweep
    rows: tuple[dict, ...]
    computed: int
    reused: int


def run_sweep(sweep: Sweep, out_dir: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              progress: Callable[[float], None] | None = None) -> SweepResult:
    """Evaluate every point not yet in ``out_dir/store`` and store each as it finishes."""
    from ..io.output import write_atomic

    store = Path(out_dir) / "store"
    store.mkdir(parents=True, exist_ok=True)
    keys = [point_key(sweep.document, p, sweep.runs) for p in sweep.points]
    rows: dict[int, dict] = {}
    for k, key in enumerate(keys):
        f = store / f"{key}.json"
        if f.exists():
            rows[k] = json.loads(f.read_text())["row"]
    todo = [k for k in range(len(keys)) if k not in rows]
    reused = len(rows)

    def done(j: int, row: dict) -> None:
        k = todo[j]
        rows[k] = row
        write_atomic(store / f"{keys[k]}.json", json.dumps({"point": sweep.points[k], "runs": sweep.runs,
                                                            "version": __version__, "row": _plain(row)}) + "\n")
        if progress is not None:
            progress(len(rows) / len(keys))

    if todo:
        with Executor(workers, scheduler) as ex:
            ex.run([(sweep.document, sweep.topology, sweep.points[k], sweep.runs) for k in todo], done)
    ordered = tuple({"index": k, **sweep.points[k], **_plain(rows[k])} for k in range(len(keys)))
    return SweepResult(sweep, ordered, len(todo), reused)


def _plain(row: dict) -> dict:
    from ..io.output import plain

    return plain(row)
