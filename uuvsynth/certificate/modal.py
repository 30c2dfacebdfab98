"""certificate — a large union component's monodromy as exact modal transitions acting on vectors.

Within one mode the error matrix is block diagonal over that mode's own components, and on a
component ``H^p = U Λ Uᵀ`` gives the exact modal transition
``(U ⊗ I) blockdiag(expm((A_s − λ_i L_s C_s) τ)) (Uᵀ ⊗ I)`` — small 3 × 3 exponentials and two
products with U. ρ(Φ) is then the dominant eigenvalue of the period's product, found by the one
ARPACK helper (:func:`uuvsynth.certificate.radius.arnoldi_radius`) acting on vectors. Mode
components above ``COMPONENT_LIMIT`` followers (dense ``eigh``) are not attempted. Used by
:mod:`uuvsynth.certificate.periodic`.
"""

from __future__ import annotations

import contextlib

import numpy as np

from ..errors import TopologyError
from ..graph.topology import Graph, blocks
from ..lmi.channel import error_operator, expm

COMPONENT_LIMIT = 5000  # followers per mode component: eigh of its block for the modal transition


_FACTORS: dict | None = None  # (graph, union component) → modal parts, inside :func:`reuse_factors` only


@contextlib.contextmanager
def reuse_factors():
    """Keep every mode's eigendecomposition computed inside the block for reuse within it (the
    certificate and the hint's dwell-time search factor the same blocks); freed on exit."""
    global _FACTORS
    outer, _FACTORS = _FACTORS, {} if _FACTORS is None else _FACTORS
    try:
        yield
    finally:
        _FACTORS = outer


def modal_parts(graph: Graph, nodes: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``(local nodes (B, s), λ (B, s), U (B, s, s))`` of the mode's components inside the union
    component ``nodes``, one entry per component size (batched ``eigh``)."""
    if _FACTORS is None:
        return _factor(graph, nodes)
    key = (id(graph), np.asarray(nodes, dtype=np.int64).tobytes())
    if key not in _FACTORS:
        _FACTORS[key] = (graph, _factor(graph, nodes))  # the graph is kept so that its id stays its own
    return _FACTORS[key][1]


def _factor(graph: Graph, nodes: np.ndarray):
    local = np.full(graph.n, -1)
    local[nodes] = np.arange(nodes.size)
    by_size: dict[int, list[np.ndarray]] = {}
    for comp in graph.components:
        if local[comp.nodes[0]] >= 0:
            if comp.size > COMPONENT_LIMIT:
                raise TopologyError(f"mode {graph.name}: the monodromy test needs the eigenvectors of a component "
                                    f"of {comp.size:,} followers, more than the {COMPONENT_LIMIT:,} it handles; split "
                                    "the fleet or certify the modes separately")
            by_size.setdefault(comp.size, []).append(comp.nodes)
    out = []
    for group in by_size.values():
        stack = np.stack(group)
        lam, U = np.linalg.eigh(blocks(graph, stack))
        out.append((local[stack], lam, U))
    return out


class ModalStep:
    """One mode's transition over one dwell on a union component, acting on node-major vectors."""

    def __init__(self, parts, A: np.ndarray, G: np.ndarray, tau: float):
        self.c = A.shape[0]
        # one c × c exponential per eigenvalue of each component
        self.pieces = [(idx, U, expm(error_operator(lam[..., None, None], A, G) * tau)) for idx, lam, U in parts]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        X = x.reshape(-1, self.c)
        out = np.empty_like(X)
        for idx, U, E in self.pieces:  # components of one size at a time: (B, s, s) @ (B, s, c)
            Y = np.einsum("bsij,bsj->bsi", E, U.transpose(0, 2, 1) @ X[idx])
            out[idx] = U @ Y
        return out.ravel()
