"""io — the graph of a topology file: followers, modes (edges and pins) and the schedule, typed.

The modes come from ``edges``/``leader`` (the fixed shorthand), ``modes``, ``edges_file`` (a CSV)
or ``generate``; :func:`uuvsynth.io.config.parse_topology` reads the rest of the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .generate import ORDERS, generate, read_edges_file
from .resources import check_design
from .scenario import VerifySettings
from .yamlio import Reader, join, kind


@dataclass(frozen=True)
class Mode:
    """One communication graph: undirected follower edges and leader pinning.

    Attributes
    ----------
    name : str
        Mode name as written in the file (``"fixed"`` for the fixed shorthand).
    edges : tuple of (i, j, a_ij)
        Undirected edges between 0-based follower indices, ``i < j``, weight ``a_ij > 0``.
    pins : tuple of (i, b_i)
        Followers that receive the leader's state, with pinning weight ``b_i > 0``.
    """

    name: str
    edges: tuple[tuple[int, int, float], ...]
    pins: tuple[tuple[int, float], ...]


@dataclass(frozen=True)
class Schedule:
    """Switching signal σ(t): a sequence of modes with a dwell time per entry.

    Attributes
    ----------
    sequence : tuple of int
        Indices into :attr:`Topology.modes`, in the order they are visited.
    dwell : tuple of float
        Dwell time τ_k of each sequence entry (s).
    order : {"cyclic", "random"}
        ``cyclic`` repeats the sequence (exact monodromy certificate, SPEC A7.4); ``random`` draws
        the next entry uniformly (simulation evidence only, SPEC A7.5).
    """

    sequence: tuple[int, ...]
    dwell: tuple[float, ...]
    order: str = "cyclic"

    @property
    def period(self) -> float:
        """Length of one cycle of the sequence (s)."""
        return float(sum(self.dwell))


def parse_followers(r: Reader, node: Any) -> tuple[str, ...]:
    if isinstance(node, (int, float)) and not isinstance(node, bool):
        count = r.integer(node, "followers", minimum=1)
        check_design(f"{r.source}: followers", count, [0])  # before building a name per follower
        return tuple(str(i) for i in range(1, count + 1))
    items = r.sequence(node, "followers", nonempty=True)
    names: list[str] = []
    seen: set[str] = set()
    for k, item in enumerate(items):
        if isinstance(item, bool) or not isinstance(item, (str, int)) or str(item).strip() == "":
            raise r.fail(f"followers[{k}]", f"a follower name must be a non-empty string, got {kind(item)}")
        if str(item) in seen:
            raise r.fail(f"followers[{k}]", f"duplicate follower '{item}'; give each follower once")
        seen.add(str(item))
        names.append(str(item))
    return tuple(names)


def _mode(r: Reader, node: Any, path: str, name: str, followers: tuple[str, ...], index: dict[str, int]) -> Mode:
    r.mapping(node, path, ("edges", "leader"))
    edges: dict[tuple[int, int], float] = {}
    for k, edge in enumerate(r.sequence(node.get("edges", []), join(path, "edges"))):
        epath = f"{join(path, 'edges')}[{k}]"
        items = r.sequence(edge, epath)
        if len(items) not in (2, 3):
            raise r.fail(epath, f"an edge is [a, b] or [a, b, weight], got {len(items)} items")
        i = r.follower(items[0], f"{epath}[0]", index)
        j = r.follower(items[1], f"{epath}[1]", index)
        if i == j:
            raise r.fail(epath, f"self-loop on '{followers[i]}'; an edge joins two different followers")
        w = r.number(items[2], f"{epath}[2]", minimum=0.0) if len(items) == 3 else 1.0
        key = (min(i, j), max(i, j))
        if key in edges and edges[key] != w:
            raise r.fail(
                epath,
                f"edge {followers[key[0]]}–{followers[key[1]]} is listed twice with weights "
                f"{edges[key]:g} and {w:g}; keep one",
            )
        edges[key] = w
    pins: dict[int, float] = {}
    lpath = join(path, "leader")
    leader = node.get("leader", [])
    if isinstance(leader, dict):
        for key, w in leader.items():
            i = r.follower(key, f"{lpath}.{key}", index)
            pins[i] = r.number(w, f"{lpath}.{key}", minimum=0.0)
    else:
        for k, item in enumerate(r.sequence(leader, lpath)):
            i = r.follower(item, f"{lpath}[{k}]", index)
            if i in pins:
                raise r.fail(f"{lpath}[{k}]", f"follower '{followers[i]}' is pinned twice")
            pins[i] = 1.0
    return Mode(
        name=name,
        edges=tuple((i, j, w) for (i, j), w in sorted(edges.items())),
        pins=tuple(sorted(pins.items())),
    )


def parse_schedule(r: Reader, node: Any, modes: tuple[Mode, ...]) -> Schedule:
    r.mapping(node, "schedule", ("sequence", "dwell", "order"), required=("dwell",))
    names = [m.name for m in modes]
    seq_node = node.get("sequence", names)
    sequence = []
    for k, item in enumerate(r.sequence(seq_node, "schedule.sequence", nonempty=True)):
        if str(item) not in names:
            import difflib

            hint = difflib.get_close_matches(str(item), names, n=1)
            did = f"; did you mean '{hint[0]}'?" if hint else ""
            raise r.fail(f"schedule.sequence[{k}]", f"unknown mode {item!r} (modes are {', '.join(names)}){did}")
        sequence.append(names.index(str(item)))
    dwell_node = node["dwell"]
    if isinstance(dwell_node, list):
        if len(dwell_node) != len(sequence):
            raise r.fail(
                "schedule.dwell",
                f"give one dwell time or one per sequence entry ({len(sequence)}), got {len(dwell_node)}",
            )
        dwell = tuple(r.number(v, f"schedule.dwell[{k}]", minimum=0.0) for k, v in enumerate(dwell_node))
    else:
        dwell = (r.number(dwell_node, "schedule.dwell", minimum=0.0),) * len(sequence)
    order = r.choice(node.get("order", "cyclic"), "schedule.order", ORDERS)
    return Schedule(sequence=tuple(sequence), dwell=dwell, order=order)


def _mode_from_arrays(r: Reader, path: str, name: str, i, j, w, pins, followers: tuple[str, ...]) -> Mode:
    """A mode from edge arrays (generated or read from a CSV): a link listed twice must keep its weight."""
    i, j, w = (np.asarray(x) for x in (i, j, w))
    order = np.lexsort((j, i))
    i, j, w = i[order], j[order], w[order]
    same = (np.diff(i) == 0) & (np.diff(j) == 0)
    if np.any(same & (np.diff(w) != 0)):
        k = int(np.flatnonzero(same & (np.diff(w) != 0))[0])
        raise r.fail(path, f"link {followers[i[k]]}–{followers[j[k]]} is listed twice with weights {w[k]:g} and "
                           f"{w[k + 1]:g}; keep one")
    keep = np.r_[True, ~same][:i.size]  # the first of each run of repeats
    edges = tuple(zip(i[keep].tolist(), j[keep].tolist(), w[keep].tolist()))
    return Mode(name, edges, tuple(pins))


def parse_graph(r: Reader, top: dict, followers: tuple[str, ...], index: dict[str, int], verify: VerifySettings):
    """The modes (and a generated schedule and the generator's record) from edges, modes,
    edges_file or generate."""
    given = [k for k in ("modes", "edges", "edges_file", "generate") if k in top]
    if len(given) > 1:
        raise r.fail(given[1], f"give one graph: '{given[0]}' and '{given[1]}' exclude each other")
    if "generate" in top:
        for key in ("leader", "schedule"):
            if key in top:
                raise r.fail(key, f"with 'generate', the {'pins' if key == 'leader' else 'modes'} are generated: "
                                  f"use generate.{'pins' if key == 'leader' else 'modes'}")
        g = generate(r, top["generate"], len(followers), index, verify.leader.start)
        pins = [(int(p), 1.0) for p in g.pins]
        modes = tuple(_mode_from_arrays(r, "generate", name, i, j, w, pins, followers) for name, i, j, w in g.modes)
        return modes, g.schedule, g.record
    if "modes" in top:
        for key in ("edges", "leader"):
            if key in top:
                raise r.fail(key, f"'{key}' at top level is the fixed shorthand; with 'modes' put it inside a mode")
        mode_nodes = top["modes"]
        if not isinstance(mode_nodes, dict) or not mode_nodes:
            raise r.fail("modes", "expected a non-empty mapping of mode name to {edges, leader}")
        return tuple(_mode(r, node, f"modes.{name}", str(name), followers, index)
                     for name, node in mode_nodes.items()), None, None
    if "edges_file" in top:
        i, j, w = read_edges_file(r, top["edges_file"], r.source, index)
        pins = _mode(r, {"leader": top.get("leader", [])}, "", "fixed", followers, index).pins
        mode = _mode_from_arrays(r, "edges_file", "fixed", i, j, w, pins, followers)
        return (mode,), None, {"edges_file": top["edges_file"]}
    if "edges" in top or "leader" in top:
        given = {k: top[k] for k in ("edges", "leader") if k in top}
        return (_mode(r, given, "", "fixed", followers, index),), None, None
    raise r.fail("", "no graph: give 'edges' and 'leader' (fixed topology), 'modes' (switching set), "
                     "'edges_file' or 'generate'")
