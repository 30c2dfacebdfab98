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
    """Switching signal σ(t): a sequence of modes with a dwell time per entry, or every admissible order.

    Attributes
    ----------
    sequence : tuple of int
        Indices into :attr:`Topology.modes`: the order they are visited (``cyclic``, ``random``), or the
        modes that may be active (``any``).
    dwell : tuple of float
        ``cyclic``, ``random``: the dwell τ_k of each sequence entry (s). ``any``: the dwells a mode may
        be held, ascending — the allowed values, or the ends ``(min, max)`` of an interval
        (``dwell_range``).
    order : {"cyclic", "random", "any"}
        ``cyclic`` repeats the sequence (exact monodromy certificate, SPEC A7.4); ``random`` draws
        the next entry uniformly (simulation evidence only, SPEC A7.5); ``any`` admits every signal
        that can be cut at switching instants into consecutive blocks no longer than ``window``, each
        jointly connected (the paper's Assumption 3), with the dwells of ``dwell`` (SPEC A7.6).
    window : float or None
        ``any``: the longest block (s).
    dwell_range : bool
        ``any``: ``dwell`` is the interval ``[min, max]``, every dwell in it admitted.
    follows : tuple of tuple of int, or None
        ``any``: per mode index, the modes that may follow it (None: any other mode of ``sequence``).
    """

    sequence: tuple[int, ...]
    dwell: tuple[float, ...]
    order: str = "cyclic"
    window: float | None = None
    dwell_range: bool = False
    follows: tuple[tuple[int, ...], ...] | None = None

    @property
    def period(self) -> float:
        """Length of one cycle of the sequence (s; cyclic and random schedules)."""
        return float(sum(self.dwell))

    @property
    def drawn(self) -> bool:
        """Whether a simulated signal is drawn from the seed (``random``, and ``any``'s admissible signals)."""
        return self.order in ("random", "any")

    def successors(self, mode: int | None) -> tuple[int, ...]:
        """``any``: the modes that may follow ``mode`` (None: the first mode of a signal, any of them)."""
        if mode is None:
            return self.sequence
        if self.follows is not None:
            return self.follows[mode]
        return tuple(m for m in self.sequence if m != mode)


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
    r.mapping(node, "schedule", ("sequence", "dwell", "order", "window", "follows"), required=("dwell",))
    names = [m.name for m in modes]
    order = r.choice(node.get("order", "cyclic"), "schedule.order", ORDERS)
    sequence = [_mode_name(r, item, f"schedule.sequence[{k}]", names)
                for k, item in enumerate(r.sequence(node.get("sequence", names), "schedule.sequence", nonempty=True))]
    if order == "any":
        return _any_order(r, node, names, sequence)
    for key in ("window", "follows"):
        if key in node:
            raise r.fail(f"schedule.{key}", f"'{key}' applies to order: any (every admissible order); "
                                            f"this schedule is {order}")
    dwell_node = node["dwell"]
    if isinstance(dwell_node, list):
        if len(dwell_node) != len(sequence):
            raise r.fail(
                "schedule.dwell",
                f"give one dwell time or one per sequence entry ({len(sequence)}), got {len(dwell_node)}",
            )
        dwell = tuple(r.number(v, f"schedule.dwell[{k}]", minimum=0.0) for k, v in enumerate(dwell_node))
    elif isinstance(dwell_node, dict):
        raise r.fail("schedule.dwell", "an interval {min, max} of dwells applies to order: any; give one dwell "
                                       "time or one per sequence entry")
    else:
        dwell = (r.number(dwell_node, "schedule.dwell", minimum=0.0),) * len(sequence)
    return Schedule(sequence=tuple(sequence), dwell=dwell, order=order)


def _mode_name(r: Reader, item: Any, path: str, names: list[str]) -> int:
    """The index of a mode named in the schedule, or a one-line error with the closest name."""
    if str(item) not in names:
        import difflib

        hint = difflib.get_close_matches(str(item), names, n=1)
        did = f"; did you mean '{hint[0]}'?" if hint else ""
        raise r.fail(path, f"unknown mode {item!r} (modes are {', '.join(names)}){did}")
    return names.index(str(item))


def _any_order(r: Reader, node: dict, names: list[str], sequence: list[int]) -> Schedule:
    """``order: any``: the modes in play, the dwells (a value, a list of values, ``{min, max}``), the
    window and, optionally, which mode may follow which."""
    if len(set(sequence)) != len(sequence):
        raise r.fail("schedule.sequence", "with order: any the sequence lists the modes that may be active, each once")
    if len(sequence) < 2:
        raise r.fail("schedule.sequence", "order: any needs at least two modes to switch between")
    dwell_node, ranged = node["dwell"], isinstance(node["dwell"], dict)
    if ranged:
        d = r.mapping(dwell_node, "schedule.dwell", ("min", "max"), required=("min", "max"))
        lo, hi = (r.number(d[k], f"schedule.dwell.{k}", minimum=0.0) for k in ("min", "max"))
        if lo > hi:
            raise r.fail("schedule.dwell", f"min ({lo:g} s) is above max ({hi:g} s); give min <= max")
        dwell = (lo, hi)
    elif isinstance(dwell_node, list):
        values = [r.number(v, f"schedule.dwell[{k}]", minimum=0.0)
                  for k, v in enumerate(r.sequence(dwell_node, "schedule.dwell", nonempty=True))]
        dwell = tuple(sorted(set(values)))
    else:
        dwell = (r.number(dwell_node, "schedule.dwell", minimum=0.0),)
    if "window" not in node:
        raise r.fail("schedule.window", "order: any needs a window (s): the longest interval of the signal that "
                                        "must be jointly connected (the paper's Assumption 3)")
    window = r.number(node["window"], "schedule.window", minimum=0.0)
    if window < dwell[0]:
        raise r.fail("schedule.window", f"the window ({window:g} s) is shorter than the shortest dwell "
                                        f"({dwell[0]:g} s): no block of the signal fits in it")
    follows = None
    if "follows" in node:
        f = r.mapping(node["follows"], "schedule.follows", tuple(names[m] for m in sequence))
        table = {m: tuple(m2 for m2 in sequence if m2 != m) for m in sequence}
        for name, nxt in f.items():
            path = f"schedule.follows.{name}"
            after = [_mode_name(r, item, f"{path}[{k}]", names)
                     for k, item in enumerate(r.sequence(nxt, path, nonempty=True))]
            stray = [names[m] for m in after if m not in sequence]
            if stray:
                raise r.fail(path, f"mode {stray[0]} is not in schedule.sequence; list only modes in play")
            if names.index(name) in after:
                raise r.fail(path, f"mode {name} may not follow itself: a switch changes the mode (a longer "
                                   "hold is a longer dwell: list it in schedule.dwell)")
            table[names.index(name)] = tuple(dict.fromkeys(after))
        follows = tuple(table.get(k, ()) for k in range(len(names)))
    return Schedule(sequence=tuple(sequence), dwell=dwell, order="any", window=window, dwell_range=ranged,
                    follows=follows)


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
