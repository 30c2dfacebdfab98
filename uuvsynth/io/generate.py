"""io — topologies too large to type: generated graphs and CSV edge lists.

A topology file may give, instead of ``edges``/``modes``::

    followers: 100000
    generate:
      graph: random-geometric      # ring | line | grid | star | complete | random-geometric | erdos-renyi
      range: 12.0                  # random-geometric: acoustic range (m) ...
      box: [100, 100, 100]         # ... vehicles uniform in this box (m, 2 or 3 sides), seeded
      seed: 0
      pins: {every: 100}           # or {nearest: 1000} (to the leader's start), or a list of followers;
                                   # reach_all: true adds a pin in each component no pin reaches
      modes: {count: 4, dropout: 0.3, dwell: 0.5, order: cyclic}   # optional: a switching set

or ``edges_file: links.csv`` (lines ``i,j[,weight]``, follower names or 1-based numbers; ``#``
comments) with ``leader:`` as usual. Other parameters: ``grid: {rows, cols}`` (rows × cols =
followers), ``erdos-renyi: {probability}`` or ``{mean_degree}``, ``weight`` for every link.
A switching set drops every link of the base graph independently in each mode with probability
``dropout`` (seeded per mode); the pins stay. Everything is seeded, so the same file always gives
the same graph, and the gains file records the generator and its seed.

This stage returns plain edge arrays; :mod:`uuvsynth.io.config` makes modes of them.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .yamlio import Reader

ORDERS = ("cyclic", "random", "any")  # the topology file's schedule.order
GENERATED_ORDERS = ("cyclic", "random")  # a generated switching set's (order: any needs a window and a file's care)

GRAPHS = ("ring", "line", "grid", "star", "complete", "random-geometric", "erdos-renyi")
_PARAMS = {"ring": (), "line": (), "star": (), "complete": (), "grid": ("rows", "cols"),
           "random-geometric": ("range", "box"), "erdos-renyi": ("probability", "mean_degree")}
_KEYS = ("graph", "seed", "weight", "pins", "modes", "range", "box", "rows", "cols", "probability", "mean_degree")


@dataclass(frozen=True)
class Generated:
    """What a generator made, for :func:`uuvsynth.io.config.parse_topology`.

    Attributes
    ----------
    modes : tuple of (name, i, j, w)
        Edge arrays of each mode (0-based, ``i < j``).
    pins : ndarray of int
        Pinned followers (0-based), weight 1, the same in every mode.
    schedule : dict or None
        ``{sequence, dwell, order}`` of a generated switching set.
    record : dict
        The generator's description for the gains file.
    """

    modes: tuple[tuple[str, np.ndarray, np.ndarray, np.ndarray], ...]
    pins: np.ndarray
    schedule: dict | None
    record: dict


def _base(r: Reader, g: dict, kind: str, n: int, rng: np.random.Generator):
    """Edges ``(i, j)`` of the base graph and, for random-geometric, the positions."""
    k = np.arange(n)
    if kind == "ring":
        if n < 3:
            raise r.fail("generate.graph", f"a ring needs at least 3 followers, got {n}")
        i, j = k, (k + 1) % n
    elif kind == "line":
        i, j = k[:-1], k[1:]
    elif kind == "star":
        i, j = np.zeros(n - 1, dtype=int), k[1:]
    elif kind == "complete":
        i, j = np.triu_indices(n, k=1)
    elif kind == "grid":
        rows = r.integer(g.get("rows"), "generate.rows", minimum=1)
        cols = r.integer(g.get("cols"), "generate.cols", minimum=1)
        if rows * cols != n:
            raise r.fail("generate.rows", f"rows × cols = {rows * cols} must equal the {n} followers")
        idx = k.reshape(rows, cols)
        i = np.r_[idx[:, :-1].ravel(), idx[:-1, :].ravel()]
        j = np.r_[idx[:, 1:].ravel(), idx[1:, :].ravel()]
    elif kind == "random-geometric":
        reach = r.number(g.get("range"), "generate.range", minimum=0.0)
        sides = r.sequence(g.get("box"), "generate.box")
        if len(sides) not in (2, 3):
            raise r.fail("generate.box", f"expected 2 or 3 side lengths [x, y] or [x, y, z] in m, got {len(sides)}")
        box = r.vector(sides, "generate.box", length=len(sides), minimum=0.0, what="side lengths in m")
        from scipy.spatial import cKDTree  # only for geometric graphs

        pos = rng.uniform(0.0, 1.0, size=(n, len(box))) * np.array(box)
        pairs = cKDTree(pos).query_pairs(reach, output_type="ndarray")
        return pairs[:, 0], pairs[:, 1], pos
    else:  # erdos-renyi
        given = [key for key in ("probability", "mean_degree") if key in g]
        if len(given) != 1:
            raise r.fail("generate", "erdos-renyi needs exactly one of 'probability' and 'mean_degree'")
        if given[0] == "probability":
            p = r.number(g["probability"], "generate.probability", minimum=0.0, maximum=1.0)
        else:
            p = min(1.0, r.number(g["mean_degree"], "generate.mean_degree", minimum=0.0) / max(1, n - 1))
        total = n * (n - 1) // 2
        m = int(rng.binomial(total, p))
        # m distinct pairs i < j, drawn uniformly: sample a few more, drop repeats, keep m
        chosen = np.zeros(0, dtype=np.int64)
        while chosen.size < m:
            draw = rng.integers(0, total, size=int(1.1 * (m - chosen.size)) + 16)
            chosen = np.unique(np.r_[chosen, draw])
        chosen = rng.permutation(chosen)[:m]
        # pair index → (i, j) with i < j, row-major over the upper triangle
        i = (n - 2 - np.floor(np.sqrt(-8 * chosen + 4 * n * (n - 1) - 7) / 2 - 0.5)).astype(np.int64)
        j = (chosen + i + 1 - n * (n - 1) // 2 + (n - i) * ((n - i) - 1) // 2).astype(np.int64)
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    return lo.astype(np.int64), hi.astype(np.int64), None


def _pins(r: Reader, node: Any, n: int, pos, leader_start, index: dict[str, int], edges) -> np.ndarray:
    if isinstance(node, list):
        return np.array(sorted({r.follower(x, f"generate.pins[{k}]", index) for k, x in enumerate(node)}), dtype=int)
    spec = r.mapping(node, "generate.pins", ("every", "nearest", "reach_all"))
    rule = [key for key in ("every", "nearest") if key in spec]
    if len(rule) > 1 or not (rule or spec.get("reach_all")):
        raise r.fail("generate.pins",
                     "give one of 'every' or 'nearest' (and/or 'reach_all: true'), or a list of followers")
    reach_all = r.boolean(spec.get("reach_all", False), "generate.pins.reach_all")
    dist = None if pos is None else np.linalg.norm(pos - np.asarray(leader_start[:pos.shape[1]]), axis=1)
    if "every" in spec:
        pins = np.arange(0, n, r.integer(spec["every"], "generate.pins.every", minimum=1))
    elif "nearest" in spec:
        count = r.integer(spec["nearest"], "generate.pins.nearest", minimum=1)
        if dist is None:
            raise r.fail("generate.pins.nearest",
                         "'nearest' needs vehicle positions: use it with graph: random-geometric")
        pins = np.sort(np.argsort(dist, kind="stable")[:min(count, n)])
    else:
        pins = np.zeros(0, dtype=int)
    if reach_all:  # one more pin in every component of the base graph that no pin reaches
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        i, j = edges
        _, label = connected_components(coo_matrix((np.ones(i.size), (i, j)), shape=(n, n)), directed=False)
        order = np.arange(n) if dist is None else np.argsort(dist, kind="stable")  # lowest index or nearest first
        first = order[np.unique(label[order], return_index=True)[1]]  # each component's first node in that order
        reached = np.unique(label[pins])
        pins = np.union1d(pins, first[~np.isin(label[first], reached)])
    return pins.astype(int)


def generate(r: Reader, node: Any, n: int, index: dict[str, int], leader_start) -> Generated:
    """Validate ``generate:`` and build the graph(s) for ``n`` followers."""
    g = r.mapping(node, "generate", _KEYS, required=("graph", "pins"))
    kind = r.choice(g["graph"], "generate.graph", GRAPHS)
    for key in ("range", "box", "rows", "cols", "probability", "mean_degree"):
        if key in g and key not in _PARAMS[kind]:
            raise r.fail(f"generate.{key}", f"'{key}' does not apply to graph {kind}")
    seed = r.integer(g.get("seed", 0), "generate.seed")
    weight = r.number(g.get("weight", 1.0), "generate.weight", minimum=0.0)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0,)))
    i, j, pos = _base(r, g, kind, n, rng)
    pins = _pins(r, g["pins"], n, pos, leader_start, index, (i, j))
    # everything `generate:` needs to rebuild the graph (drop "links"), plus the link count
    record = {"graph": kind, "seed": seed, **{k: g[k] for k in (*_PARAMS[kind], "weight") if k in g},
              "pins": g["pins"], "links": int(i.size)}
    w = np.full(i.size, weight)
    if "modes" not in g:
        return Generated((("fixed", i, j, w),), pins, None, record)
    m = r.mapping(g["modes"], "generate.modes", ("count", "dropout", "dwell", "order"), required=("count", "dwell"))
    count = r.integer(m["count"], "generate.modes.count", minimum=2)
    dropout = r.number(m.get("dropout", 0.0), "generate.modes.dropout", minimum=0.0, strict=False)
    if dropout >= 1.0:
        raise r.fail("generate.modes.dropout", f"must be in [0, 1) (a probability per link and mode), got {dropout:g}")
    dwell = r.number(m["dwell"], "generate.modes.dwell", minimum=0.0)
    order = r.choice(m.get("order", "cyclic"), "generate.modes.order", GENERATED_ORDERS)
    modes = []
    for k in range(count):  # each mode drops every link independently, with its own stream
        keep = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, k))).random(i.size) >= dropout
        modes.append((f"M{k + 1}", i[keep], j[keep], w[keep]))
    record["modes"] = {"count": count, "dropout": dropout, "dwell": dwell, "order": order}
    schedule = {"sequence": [name for name, *_ in modes], "dwell": dwell, "order": order}
    return Generated(tuple(modes), pins, schedule, record)


def read_edges_file(r: Reader, node: Any, source: str, index: dict[str, int]) -> tuple[np.ndarray, ...]:
    """Edges of ``edges_file:`` (a CSV of ``i,j[,weight]``, relative to the topology file)."""
    if not isinstance(node, str) or not node:
        raise r.fail("edges_file", "expected the path of a CSV file of lines i,j[,weight]")
    path = Path(os.path.normpath(Path(source).parent / node))  # an absolute node replaces the parent
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise r.fail("edges_file", f"cannot read {path} ({exc.strerror})") from None
    rows, cols, weights = [], [], []
    for number, line in enumerate(lines, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        parts = [p.strip() for p in text.split(",")]
        where = f"edges_file ({path}, line {number})"
        if len(parts) not in (2, 3):
            raise r.fail(where, f"a line is i,j or i,j,weight, got {line!r}")
        a, b = (r.follower(p, where, index) for p in parts[:2])
        if a == b:
            raise r.fail(where, f"self-loop on '{parts[0]}'; a link joins two different followers")
        w = 1.0
        if len(parts) == 3:
            try:
                w = float(parts[2])
            except ValueError:
                raise r.fail(where, f"weight {parts[2]!r} is not a number") from None
            if not (np.isfinite(w) and w > 0):
                raise r.fail(where, f"weight must be finite and > 0, got {parts[2]}")
        rows.append(min(a, b))
        cols.append(max(a, b))
        weights.append(w)
    if not rows:
        raise r.fail("edges_file", f"{path} has no links")
    return np.array(rows), np.array(cols), np.array(weights)
