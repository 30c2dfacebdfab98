"""The any-order certificate (SPEC A7.6) against references that do not share its code.

* ``reference_switching`` (tests/) was written from the issue's text alone: it decides whether a periodic
  word is admissible from the definition (cut points, blocks ≤ window, jointly connected) and takes exact
  products of ``expm``. Every admissible periodic word's rate is attained by a signal, so it can never
  exceed the proven upper bound, and the enumerated cycles must find the worst of the short ones.
* The counterexample is a cyclic schedule: its monodromy (``certificate.periodic``) is the lower bound.
* A Lyapunov certificate is re-checked in NumPy: a perturbed or indefinite one proves nothing better.

Tolerances: the rates are ``ln ρ / T`` of products of a few ``expm`` of 12 × 12 matrices with entries O(10);
ρ agrees to ``1e-8`` relative between two orders of multiplication (cond of the eigenvectors ≪ 1e6),
i.e. ``1e-8`` on ln ρ, far below the 1e-6 used.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import reference_switching as ref

from uuvsynth.certificate import anyorder as ao
from uuvsynth.certificate.network import network_certificate
from uuvsynth.certificate.network.orders import SYSTEMS, out_of_reach, piece_maps
from uuvsynth.certificate.periodic import schedule_monodromy
from uuvsynth.graph.signals import admissible
from uuvsynth.graph.topology import topology_graphs, union_graph
from uuvsynth.io.config import load_topology, parse_topology
from uuvsynth.io.yamlio import read_yaml
from uuvsynth.lmi.channel import controller_parts, observer_parts
from uuvsynth.study.netdesign import pole_gains

from helpers import EXAMPLES

RATE_TOL = 1e-6  # 1/s (module docstring)
LAMBDA0 = 2 - 2 * math.cos(math.pi / 9)  # the paper set's least λ over the modes: a path of 4 pinned at an end
# the paper's four modes, followers 0..3 (F1..F4): (edges, pins)
PAPER = [([(0, 1), (1, 2), (2, 3)], [0]), ([(0, 1)], [0]), ([(2, 0), (0, 1), (2, 3)], [2]), ([(2, 3), (0, 1)], [3])]


def paper_topology(window=1.0, dwell=0.5, follows=None):
    name = [f"F{i + 1}" for i in range(4)]
    modes = {f"G{k + 1}": {"edges": [[name[i], name[j]] for i, j in e], "leader": [name[p] for p in pins]}
             for k, (e, pins) in enumerate(PAPER)}
    schedule = {"sequence": list(modes), "order": "any", "dwell": dwell, "window": window}
    if follows:
        schedule["follows"] = follows
    return parse_topology({"followers": name, "modes": modes, "schedule": schedule}, "any.yaml")


def error_system(top, parts):
    graphs = topology_graphs(top)
    automaton = admissible(graphs, top.schedule)
    union = union_graph([graphs[m] for m in top.schedule.sequence])
    return graphs, automaton, ao.System.of_error(graphs, automaton, [c.nodes for c in union.components], *parts)


@pytest.fixture(scope="module")
def strong():
    """The default design (the LMIs at λ0): its observer diverges on G2, G1, G2, … (the issue's example)."""
    from uuvsynth.study.design import design

    return design(paper_topology()).gains


@pytest.fixture(scope="module")
def gentle():
    """Poles at −1 at λ0: the issue's example of gains stable under every order with a 1 s window."""
    return pole_gains(1.0, 1.0, LAMBDA0)


def test_lambda0_is_the_closed_form():
    from uuvsynth.graph.spectra import analyze

    assert analyze(paper_topology()).lambda0 == pytest.approx(LAMBDA0, rel=1e-12)


@pytest.mark.parametrize("which", ["observer", "tracking"])
def test_short_cycles_against_brute_force(which, strong, gentle, monkeypatch):
    monkeypatch.setattr(ao, "CYCLE_LIMIT", 10**6)  # every cycle of up to CYCLE_PIECES pieces
    top = paper_topology()
    for gains in (strong, gentle):
        parts = observer_parts(gains.L_s) if which == "observer" else controller_parts(gains.K_s)
        graphs, automaton, system = error_system(top, parts)
        rate, word = ref.worst_periodic_rate(4, PAPER, *parts, [0.5], 1.0, 4)
        b = ao.bound(system, which, budget=30)
        # a block holds at most two pieces, so a word of ≤ 4 pieces has a cycle of cuts of ≤ 8 pieces
        assert b.lower >= rate - RATE_TOL, (word, b.witness)
        assert b.upper >= rate - RATE_TOL  # sound: no admissible signal grows faster than proven
        w = b.witness
        assert ref.periodic_admissible(4, PAPER, w.pieces, 1.0)
        assert b.lower == pytest.approx(ref.period_rate(4, PAPER, *parts, w.pieces), abs=RATE_TOL)


def accepts(automaton, word) -> bool:
    """Whether the automaton has an infinite run on ``word`` repeated: the states reachable after each
    repetition stay nonempty (König's lemma) until the set of them repeats."""
    index = {(ℓ.mode, ℓ.dwell): k for k, ℓ in enumerate(automaton.letters)}
    current, seen = frozenset(s for s in automaton.starts if automaton.states[s][2] is None), set()
    while current and current not in seen:
        seen.add(current)
        for mode, dwell in word:
            current = frozenset(q2 for q in current for k, q2 in automaton.outgoing[q] if k == index[mode, dwell])
    return bool(current)


DEAD_END = {"G1": ["G2"], "G2": ["G1"], "G3": ["G4"], "G4": ["G3"]}  # at 0.9 s every other block is G2 or G4 alone


@pytest.mark.parametrize("window, dwells, follows", [
    (1.0, [0.5], None), (1.5, [0.5, 1.0], None), (1.0, [0.5], {"G1": ["G2", "G3"], "G2": ["G1"]}),
    (0.9, [0.5], DEAD_END)])
def test_the_automaton_admits_exactly_the_admissible_periodic_words(window, dwells, follows):
    import itertools

    top = paper_topology(window=window, dwell=dwells, follows=follows)
    automaton = admissible(topology_graphs(top), top.schedule)
    fol = None if follows is None else {int(k[1]) - 1: {int(m[1]) - 1 for m in v} for k, v in follows.items()}
    fol = None if fol is None else {m: fol.get(m, {0, 1, 2, 3} - {m}) for m in range(4)}
    pieces = [(m, d) for m in range(4) for d in dwells]
    for length in range(1, 5):
        for word in itertools.product(pieces, repeat=length):
            assert accepts(automaton, word) == ref.periodic_admissible(4, PAPER, word, window, follows=fol), word


def test_no_admissible_signal_leaves_no_state():
    top = paper_topology(window=0.9, follows=DEAD_END)
    assert admissible(topology_graphs(top), top.schedule).states == ()


def test_counterexample_is_a_cyclic_schedule_with_that_monodromy(strong):
    top = paper_topology()
    cert = ao.any_order_certificate(topology_graphs(top), top.schedule, strong)
    b = cert.bounds["observer"]
    assert b.verdict == "refuted" and cert.refuted and not cert.certified
    mono = schedule_monodromy(topology_graphs(top), ao.witness_cycle(b.witness), strong.L_s, strong.K_s)
    assert mono.obs.rho == pytest.approx(b.witness.rho, rel=1e-8)
    assert math.log(mono.obs.rho) / mono.period == pytest.approx(b.lower, abs=RATE_TOL)
    sched = ao.witness_schedule(b.witness, cert.names)
    assert sched["order"] == "cyclic" and len(sched["sequence"]) == len(sched["dwell"]) == len(b.witness.pieces)


def test_gentle_gains_are_certified_and_the_upper_is_proven(gentle):
    top = paper_topology()
    cert = ao.any_order_certificate(topology_graphs(top), top.schedule, gentle)
    assert cert.certified
    for b in cert.bounds.values():
        assert b.lower <= b.upper < 0


def test_larger_window_never_certifies_what_a_smaller_refutes(strong):
    small = paper_topology(window=1.0)
    refuted = ao.any_order_certificate(topology_graphs(small), small.schedule, strong)
    w = refuted.bounds["observer"].witness
    assert refuted.bounds["observer"].lower >= 0
    for window in (1.5, 2.0):
        large = paper_topology(window=window)
        assert ref.periodic_admissible(4, PAPER, w.pieces, window)  # the counterexample stays admissible
        cert = ao.any_order_certificate(topology_graphs(large), large.schedule, strong)
        b = cert.bounds["observer"]
        assert b.verdict != "certified"
        assert b.lower >= refuted.bounds["observer"].lower - RATE_TOL


def test_a_single_allowed_cycle_is_the_cyclic_certificate():
    # G1 → G2 → G3 → G4 → G1 only, window 2 s: the admissible signals are that cycle from any phase
    follows = {"G1": ["G2"], "G2": ["G3"], "G3": ["G4"], "G4": ["G1"]}
    top = paper_topology(window=2.0, follows=follows)
    graphs = topology_graphs(top)
    from uuvsynth.io.modes import Schedule

    cyclic = Schedule(sequence=(0, 1, 2, 3), dwell=(0.5,) * 4, order="cyclic")
    for a in (1.0, 4.0):
        gains = pole_gains(a, a, LAMBDA0)
        mono = schedule_monodromy(graphs, cyclic, gains.L_s, gains.K_s)
        cert = ao.any_order_certificate(graphs, top.schedule, gains)
        for name, rho in (("observer", mono.obs.rho), ("tracking", mono.ctl.rho)):
            b = cert.bounds[name]
            assert b.lower == pytest.approx(math.log(rho) / 2.0, abs=RATE_TOL)
            assert b.upper >= b.lower - RATE_TOL
            assert (b.verdict == "certified") == (rho < 1)  # both decided, and alike


def test_proven_rate_rejects_a_sabotaged_certificate(gentle):
    top = paper_topology()
    _, automaton, system = error_system(top, observer_parts(gentle.L_s))
    (F, E), = system.pieces
    lower = system.lower(math.inf).rate
    P = ao._Lmi(automaton, E, len(automaton.states)).solve(lower + 0.05)
    assert P is not None
    honest = ao.proven_rate(automaton, F, E, P)
    assert lower - RATE_TOL <= honest <= lower + 0.06
    rng = np.random.default_rng(7)
    for _ in range(20):  # whatever matrices are offered, none proves a rate below an attained one
        bad = [p + rng.standard_normal(p.shape) * 0.3 * np.abs(p).max() for p in P]
        bad = [(b + b.T) / 2 for b in bad]
        assert ao.proven_rate(automaton, F, E, bad) >= lower - RATE_TOL
    flipped = [p.copy() for p in P]
    flipped[0][0, 0] = -flipped[0][0, 0]  # not positive definite: no Lyapunov function at all
    assert ao.proven_rate(automaton, F, E, flipped) == math.inf
    swapped = P[1:] + P[:1]  # every matrix at the wrong state
    assert ao.proven_rate(automaton, F, E, swapped) > honest


def test_descent_finds_a_certificate_that_numpy_confirms(gentle):
    top = paper_topology()
    _, automaton, system = error_system(top, controller_parts(gentle.K_s))
    (F, E), = system.pieces
    lower = system.lower(math.inf).rate
    rate, C = ao._descend(automaton, F, E, len(automaton.states), lower + 0.02, math.inf)
    assert lower - RATE_TOL <= rate < 0
    assert ao.proven_rate(automaton, F, E, [C @ C.T] * len(automaton.states)) >= rate - RATE_TOL


def test_a_dwell_interval_covers_every_dwell_in_it(gentle):
    # dwells anywhere in [0.5, 1] s: every fixed dwell's signals are among them, so the upper bound covers them
    parts = observer_parts(gentle.L_s)
    interval = paper_topology(window=1.5, dwell={"min": 0.5, "max": 1.0})
    cert = ao.any_order_certificate(topology_graphs(interval), interval.schedule, gentle, systems=("observer",),
                                    budget=10)
    b = cert.bounds["observer"]
    assert b.upper is not None and b.upper >= b.lower
    for dwell in (0.5, 0.6, 0.85, 1.0):  # 0.6 and 0.85 are inside cells, not on the grid
        lower = error_system(paper_topology(window=1.5, dwell=dwell), parts)[2].lower(math.inf).rate
        assert b.upper >= lower - RATE_TOL
    assert all(0.5 <= d <= 1.0 for _, d in b.witness.pieces)  # the counterexample's dwells are in the interval
    assert ref.periodic_admissible(4, PAPER, b.witness.pieces, 1.5)


def test_on_a_network_the_counterexample_is_the_cyclic_network_certificate():
    # the lifted piece maps compose: an admissible periodic signal's product is its cyclic schedule's period map
    top = load_topology(EXAMPLES / "any_order" / "paper_any_network.yaml")
    graphs, gains = topology_graphs(top), pole_gains(1.6, 1.6, LAMBDA0)
    assert out_of_reach(top, top.verify) is None
    automaton = admissible(graphs, top.schedule)
    maps = piece_maps(top, graphs, gains, top.verify, automaton, SYSTEMS[0][0])
    w = ao.System(automaton, [([None] * len(maps), maps)]).lower(math.inf)
    cyclic = replace(top, schedule=ao.witness_cycle(w))
    net = network_certificate(cyclic, graphs, gains, laws=("deso",))
    assert net.deso.rho == pytest.approx(w.rho, rel=1e-8)


@pytest.mark.parametrize("schedule, words", [
    ({"dwell": {"min": 0.5, "max": 1.0}}, "dwell interval"), ({"dwell": 0.55}, "not a whole number")])
def test_a_network_the_bounds_cannot_reach_says_so(schedule, words):
    doc, _ = read_yaml(EXAMPLES / "any_order" / "paper_any_network.yaml")
    doc["schedule"].update(schedule, window=2.0)
    top = parse_topology(doc, "net.yaml")
    net = network_certificate(top, topology_graphs(top), pole_gains(1.6, 1.6, LAMBDA0))
    assert not net.certified and net.every_order is None
    assert words in net.reason and "out of reach" in net.reason
