"""The graph kernel against brute force: H from its definition, components by transitive closure,
zero eigenvalues and λ_max from dense eigvalsh — for batches of random small graphs, on the dense
path and on the sparse block-diagonal one."""

from __future__ import annotations

import numpy as np
import pytest

from uuvsynth.graph import kernel
from uuvsynth.graph.topology import mode_graph
from uuvsynth.io.config import parse_topology

EPS = np.finfo(float).eps


def random_batch(rng, count: int, n: int):
    """``count`` random graphs over ``n`` nodes: edge arrays (k, i, j, w) with some edges listed
    twice (as a union of modes lists them), weights in [0.2, 3], a few pins or none."""
    k, i, j, w = [], [], [], []
    b = np.zeros((count, n))
    for g in range(count):
        pairs = [(a, c) for a in range(n) for c in range(a + 1, n) if rng.random() < rng.uniform(0.05, 0.5)]
        pairs += pairs[: rng.integers(0, 3)]  # repeated edges add up
        k += [g] * len(pairs)
        i += [a for a, _ in pairs]
        j += [c for _, c in pairs]
        w += list(rng.uniform(0.2, 3.0, len(pairs)))
        pins = rng.choice(n, size=rng.integers(0, min(n, 2) + 1), replace=False)
        b[g, pins] = rng.uniform(0.2, 3.0, pins.size)
    as_int = (np.array(x, dtype=np.int64) for x in (k, i, j))
    return (*as_int, np.array(w), b)


def brute_H(n, k, i, j, w, b):
    """H = L + B entry by entry from its definition (SPEC A1)."""
    H = np.zeros((b.shape[0], n, n))
    for g, a, c, x in zip(k, i, j, w):
        H[g, a, c] -= x
        H[g, c, a] -= x
        H[g, a, a] += x
        H[g, c, c] += x
    H[:, np.arange(n), np.arange(n)] += b
    return H


def brute_labels(H):
    """Smallest node reachable from each node: transitive closure of the adjacency pattern."""
    n = H.shape[-1]
    reach = (H != 0) | np.eye(n, dtype=bool)
    for _ in range(n):
        reach = (reach.astype(int) @ reach.astype(int)) > 0
    return np.argmax(reach, axis=-1)  # first True in each row


@pytest.mark.parametrize("sparse", [False, True])
@pytest.mark.parametrize("n", [1, 2, 5, 9])
def test_kernel_against_brute_force(monkeypatch, sparse, n):
    rng = np.random.default_rng(n + 100 * sparse)
    count = 40
    k, i, j, w, b = random_batch(rng, count, n)
    if sparse:  # the large-fleet path (CSR block-diagonal, csgraph) on graphs small enough to check
        monkeypatch.setattr(kernel, "DENSE_LIMIT", 0)
    d = kernel.degrees(n, count, k, i, j, w)
    H = kernel.matrices(n, k, i, j, w, d + b, -1.0)
    if sparse:
        H = np.stack([H[g * n:(g + 1) * n, g * n:(g + 1) * n].toarray() for g in range(count)])
        assert kernel.matrices(n, k, i, j, w, d + b, -1.0).nnz <= count * n + 2 * k.size
    exact = brute_H(n, k, i, j, w, b)
    # same sums in another order: rounding of a sum of at most n + 2 terms of size ≤ ‖H‖∞
    scale = np.abs(exact).sum(axis=-1).max()
    np.testing.assert_allclose(H, exact, rtol=0, atol=(n + 2) * EPS * scale)

    labels = kernel.component_labels(n, count, k, i, j)
    np.testing.assert_array_equal(labels, brute_labels(exact))
    pinned = kernel.reached(labels, b)
    brute_pinned = np.array([[b[g, labels[g] == labels[g, v]].max() > 0 for v in range(n)] for g in range(count)])
    np.testing.assert_array_equal(pinned, brute_pinned)

    lam = np.linalg.eigvalsh(exact)
    # eigvalsh's error is about n·eps·‖H‖ (≈ 1e-14 here); the smallest positive eigenvalue of these
    # graphs (weights ≥ 0.2, n ≤ 9: at least ~1e-3) lies far above sqrt(eps)·‖H‖ (≈ 1e-7).
    zeros = np.sum(lam <= np.sqrt(EPS) * scale, axis=1)
    np.testing.assert_array_equal(kernel.zero_count(labels, pinned), zeros)
    for g in range(count):
        bound = kernel.gershgorin(H[g])
        assert lam[g, -1] <= bound * (1 + n * EPS)
        assert bound == pytest.approx(np.max(2 * d[g] + b[g]), rel=(n + 2) * EPS)  # the 2 d_i + b_i form
    assert kernel.gershgorin(np.zeros((0, 0))) == 0.0


def test_mode_edges_sum_a_cycles_modes():
    """A union of modes (Assumption 3) is the sum of their H; pins add up."""
    doc = {"followers": 4, "modes": {"A": {"edges": [[1, 2, 0.5], [3, 4]], "leader": [1]},
                                     "B": {"edges": [[1, 2, 2.0]], "leader": [1, 4]}},
           "schedule": {"dwell": 0.5}}
    top = parse_topology(doc, "union.yaml")
    k, i, j, w, b = kernel.mode_edges(4, [list(top.modes), [top.modes[0]], [top.modes[1]]])
    H = kernel.matrices(4, k, i, j, w, kernel.degrees(4, 3, k, i, j, w) + b, -1.0)
    np.testing.assert_array_equal(H[0], H[1] + H[2])  # exact: sums of binary fractions
    for g, mode in zip(H[1:], top.modes):
        np.testing.assert_array_equal(g, mode_graph(mode, 4).H)
