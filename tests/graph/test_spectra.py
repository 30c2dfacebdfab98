"""Graph matrices and spectra (SPEC A1): Example 1, positivity, zero eigenvalues, relabelling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uuvsynth.errors import TopologyError
from uuvsynth.graph.spectra import analyze, check_assumptions, mode_spectrum
from uuvsynth.graph.topology import mode_graph
from uuvsynth.io.config import Mode, load_topology, parse_topology

from helpers import CONFIGS

SQRT5 = np.sqrt(5.0)


def test_example1_exact():
    top = load_topology(CONFIGS / "example1.yaml")
    a = analyze(top)
    m = a.modes[0]
    np.testing.assert_allclose(m.eigenvalues, [0.0, (3 - SQRT5) / 2, 2.0, (3 + SQRT5) / 2], rtol=0, atol=1e-12)
    (c12, c34) = m.components
    assert c12.names == ("1", "2") and c12.pinned
    np.testing.assert_allclose(c12.eigenvalues, [(3 - SQRT5) / 2, (3 + SQRT5) / 2], rtol=0, atol=1e-12)
    assert c34.names == ("3", "4") and not c34.pinned
    np.testing.assert_allclose(c34.eigenvalues, [0.0, 2.0], rtol=0, atol=1e-12)
    assert m.lambda_min == pytest.approx((3 - SQRT5) / 2, abs=1e-12)
    # Valid as a mode, not as a fixed topology (SPEC B2).
    assert not a.assumption.holds and a.assumption.unreachable == ("3", "4")
    with pytest.raises(TopologyError, match=r"example1.yaml: leader: followers 3, 4 are not reachable"):
        check_assumptions(a)


def test_example1_structure_matrices():
    H = mode_graph(load_topology(CONFIGS / "example1.yaml").modes[0], 4).dense_H()
    np.testing.assert_array_equal(H, [[2, -1, 0, 0], [-1, 1, 0, 0], [0, 0, 1, -1], [0, 0, -1, 1]])


def test_paper_switching_lambda_bar():
    a = analyze(load_topology(CONFIGS / "paper_switching.yaml"))
    # G1, a path of 4 pinned at one end: eigenvalues 2 − 2 cos((2k − 1)π/9), the least at k = 1
    assert a.lambda0 == pytest.approx(2 - 2 * np.cos(np.pi / 9), rel=1e-12) and a.lambda0_mode == "G1"
    assert a.assumption.name == "Assumption 3" and a.assumption.holds
    assert a.assumption.lambda_min > 0


# ---- strategies that build valid graphs directly -------------------------------------------------


@st.composite
def graphs(draw, max_n=9, reachable=False):
    """A random undirected weighted graph with pins. With ``reachable``, every component is pinned."""
    n = draw(st.integers(1, max_n))
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    chosen = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=len(pairs))) if pairs else []
    weight = st.floats(0.1, 10.0, allow_nan=False)
    edges = tuple(sorted((i, j, draw(weight)) for i, j in chosen))
    pins = set(draw(st.lists(st.integers(0, n - 1), unique=True, max_size=n)))
    mode = Mode("m", edges, tuple((i, 1.0) for i in sorted(pins)))
    if reachable:  # pin the smallest node of every unpinned component
        g = mode_graph(mode, n)
        pins |= {int(c.nodes[0]) for c in g.components if not c.pinned}
        mode = Mode("m", edges, tuple((i, draw(weight)) for i in sorted(pins)))
    return mode, n


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(graphs(reachable=True))
def test_reachable_graph_has_positive_definite_H(case):
    mode, n = case
    H = mode_graph(mode, n).dense_H()
    np.testing.assert_array_equal(H, H.T)
    assert np.linalg.eigvalsh(H)[0] > 1e-9  # Lemma 3 (a weight ≥ 0.1 keeps this far from rounding)
    assert mode_graph(mode, n).unreachable.size == 0


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(graphs())
def test_one_zero_eigenvalue_per_unpinned_component(case):
    mode, n = case
    g = mode_graph(mode, n)
    spec = mode_spectrum(g, tuple(str(i) for i in range(n)))
    unpinned = sum(not c.pinned for c in g.components)
    # Independent count: zero eigenvalues of the whole H by dense eigvalsh, relative to its scale.
    lam = np.linalg.eigvalsh(g.dense_H())
    scale = max(1.0, np.abs(lam).max())
    assert int(np.sum(np.abs(lam) < 1e-9 * scale)) == unpinned == spec.zero_count
    np.testing.assert_allclose(spec.eigenvalues, lam, atol=1e-9 * scale)
    assert np.all(spec.positive > 0)
    # L 1 = 0 on each unpinned component.
    for c in g.components:
        if not c.pinned:
            ones = np.zeros(n)
            ones[list(c.nodes)] = 1.0
            np.testing.assert_allclose(g.H @ ones, 0.0, atol=1e-12)


@pytest.mark.slow
@settings(max_examples=100, deadline=None)
@given(graphs(), st.randoms(use_true_random=False))
def test_relabelling_permutes_H_and_keeps_spectrum(case, rnd):
    mode, n = case
    perm = list(range(n))
    rnd.shuffle(perm)  # follower i becomes follower perm[i]
    relabelled = Mode(
        "m",
        tuple(sorted((min(perm[i], perm[j]), max(perm[i], perm[j]), w) for i, j, w in mode.edges)),
        tuple(sorted((perm[i], w) for i, w in mode.pins)),
    )
    H, H2 = mode_graph(mode, n).dense_H(), mode_graph(relabelled, n).dense_H()
    P = np.zeros((n, n))
    P[perm, range(n)] = 1.0  # P e_i = e_perm[i]
    np.testing.assert_allclose(H2, P @ H @ P.T, atol=0)
    names = tuple(str(i) for i in range(n))
    s1, s2 = mode_spectrum(mode_graph(mode, n), names), mode_spectrum(mode_graph(relabelled, n), names)
    np.testing.assert_allclose(s1.eigenvalues, s2.eigenvalues, atol=1e-10)
    assert s1.zero_count == s2.zero_count


def test_union_assumption_uses_one_cycle_only():
    doc = {
        "followers": 2,
        "modes": {"A": {"leader": [1]}, "B": {"edges": [[1, 2]]}, "C": {"leader": [2]}},
        "schedule": {"sequence": ["A", "C"], "dwell": 1.0},  # B never visited: 1 and 2 never talk
    }
    a = analyze(parse_topology(doc, "t.yaml"))
    assert a.assumption.holds  # A and C pin both followers directly
    doc["schedule"]["sequence"] = ["A", "A"]
    a = analyze(parse_topology(doc, "t.yaml"))
    assert not a.assumption.holds and a.assumption.unreachable == ("2",)
    with pytest.raises(TopologyError, match="schedule.sequence"):
        check_assumptions(a)


def test_mode_without_positive_eigenvalue_is_skipped_in_lambda_bar():
    doc = {
        "followers": 2,
        "modes": {"silent": {}, "on": {"edges": [[1, 2]], "leader": [1]}},
        "schedule": {"dwell": 1.0},
    }
    a = analyze(parse_topology(doc, "t.yaml"))
    assert a.modes[0].lambda_min is None and a.modes[0].zero_count == 2
    assert a.lambda0_mode == "on" and a.lambda0 == pytest.approx((3 - SQRT5) / 2, abs=1e-12)
