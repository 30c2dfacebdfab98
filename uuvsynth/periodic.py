"""Stage 5a — switching schedules: one-period transition matrices and what they prove (SPEC A7.4–A7.5).

For a cyclic schedule ``σ_1..σ_M`` with dwells ``τ_1..τ_M`` the estimation and tracking errors
over one period are ``Φ_obs = Π_{k=M..1} expm((I_N ⊗ A_s − H_σk ⊗ L_s C_s) τ_k)`` and likewise
``Φ_ctl``; the full error system is block triangular, so ``ρ(Φ_obs) < 1`` and ``ρ(Φ_ctl) < 1``
decide its stability exactly — joint connectivity alone does not. A random-order schedule gets a
sufficient test instead: every product of ``m`` transitions contracts in the 2-norm (a bound on
the joint spectral radius). The dwell-time map is ρ over a grid of common dwell times.

NumPy only (:func:`uuvsynth.channel.expm`), so deployed gains are re-certified without SciPy.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .channel import A_0s, A_s, B_0s, C_s, expm
from .config import Schedule
from .topology import Graph

JSR_PRODUCTS = 4096  # most products the all-orders bound of a random schedule may enumerate


@dataclass(frozen=True)
class Monodromy:
    """One-period monodromy of the observer and tracking error systems (A7.4).

    Attributes
    ----------
    rho_obs, rho_ctl : float
        Spectral radii of Φ_obs (3N × 3N) and Φ_ctl (2N × 2N).
    period : float
        Σ τ_k (s).
    rate_obs, rate_ctl : float
        ``ln ρ / period`` (1/s): negative when the error decays.
    """

    rho_obs: float
    rho_ctl: float
    period: float

    @property
    def rate_obs(self) -> float:
        return float(np.log(self.rho_obs) / self.period)

    @property
    def rate_ctl(self) -> float:
        return float(np.log(self.rho_ctl) / self.period)


@dataclass(frozen=True)
class DwellMap:
    """ρ(Φ_obs), ρ(Φ_ctl) of the cyclic sequence for a common dwell time τ per entry (A7.5).

    Attributes
    ----------
    dwell : ndarray, shape (G,)
        Common dwell times (s).
    rho_obs, rho_ctl : ndarray, shape (G,)
    stable : tuple of (float, float)
        Closed ranges of the grid where both radii are below 1.
    """

    dwell: np.ndarray
    rho_obs: np.ndarray
    rho_ctl: np.ndarray
    stable: tuple[tuple[float, float], ...]


def observer_error_matrix(H: np.ndarray, L_s: np.ndarray) -> np.ndarray:
    """``I_N ⊗ A_s − H ⊗ L_s C_s`` of (59) for one channel, shape (3N, 3N), node-major; H dense."""
    n = H.shape[0]
    return np.kron(np.eye(n), A_s) - np.kron(H, np.outer(L_s, C_s[0]))


def controller_error_matrix(H: np.ndarray, K_s: np.ndarray) -> np.ndarray:
    """``I_N ⊗ A_0s + H ⊗ B_0s K_s`` of (61) for one channel, shape (2N, 2N), node-major; H dense."""
    n = H.shape[0]
    return np.kron(np.eye(n), A_0s) + np.kron(H, np.outer(B_0s[:, 0], K_s))


def _radius(M: np.ndarray) -> np.ndarray:
    """Spectral radius over the last two axes."""
    return np.max(np.abs(np.linalg.eigvals(M)), axis=-1)


def _transitions(graphs: tuple[Graph, ...], sequence, L_s, K_s, dwell: np.ndarray):
    """expm of each sequence entry's error matrices, for each dwell in ``dwell`` (shape (G, k))."""
    obs, ctl = [], []
    for k, mode in enumerate(sequence):
        H = graphs[mode].dense_H()
        tau = dwell[:, k][:, None, None]
        obs.append(expm(observer_error_matrix(H, L_s)[None] * tau))
        ctl.append(expm(controller_error_matrix(H, K_s)[None] * tau))
    return obs, ctl


def _period_product(factors: list[np.ndarray]) -> np.ndarray:
    """Π_{k=M..1} factors[k] (the first entry acts first), batched over the leading axis."""
    out = factors[0]
    for F in factors[1:]:
        out = F @ out
    return out


def schedule_monodromy(graphs: tuple[Graph, ...], schedule: Schedule, L_s: np.ndarray, K_s: np.ndarray) -> Monodromy:
    """Exact one-period test of a cyclic schedule over the given mode graphs (A7.4)."""
    obs, ctl = _transitions(graphs, schedule.sequence, L_s, K_s, np.asarray(schedule.dwell)[None, :])
    return Monodromy(rho_obs=float(_radius(_period_product(obs))[0]),
                     rho_ctl=float(_radius(_period_product(ctl))[0]), period=schedule.period)


def monodromy(analysis, L_s: np.ndarray, K_s: np.ndarray) -> Monodromy:
    """Exact one-period test of the analysed topology's cyclic schedule (A7.4).

    ``Φ_obs = Π_{k=M..1} expm((I_N ⊗ A_s − H_σk ⊗ L_s C_s) τ_k)``, likewise ``Φ_ctl``.
    """
    return schedule_monodromy(analysis.graphs, analysis.topology.schedule, L_s, K_s)


def all_orders_bound(graphs: tuple[Graph, ...], schedule: Schedule, L_s: np.ndarray,
                     K_s: np.ndarray) -> tuple[float, float, int]:
    """Upper bound on the joint spectral radius of the schedule's transition matrices (random order).

    For the longest product length ``m`` with ``M^m ≤ JSR_PRODUCTS``, returns
    ``max ‖Π‖₂^(1/m)`` over all products of ``m`` entries, for the observer and the tracking error,
    and ``m``. A value below 1 proves convergence for every order of the entries; above 1 proves
    nothing.
    """
    obs, ctl = _transitions(graphs, schedule.sequence, L_s, K_s, np.asarray(schedule.dwell)[None, :])
    entries = len(schedule.sequence)
    m = max(1, int(np.floor(np.log(JSR_PRODUCTS) / np.log(max(entries, 2)))))
    bounds = []
    for mats in (np.stack([o[0] for o in obs]), np.stack([c[0] for c in ctl])):
        prods = mats
        for _ in range(m - 1):  # all products of length m, built by one more factor at a time
            prods = (mats[:, None] @ prods[None]).reshape(-1, *mats.shape[1:])
        bounds.append(float(np.max(np.linalg.norm(prods, ord=2, axis=(1, 2))) ** (1.0 / m)))
    return bounds[0], bounds[1], m


def dwell_map(analysis, L_s: np.ndarray, K_s: np.ndarray, dwell: np.ndarray) -> DwellMap:
    """ρ(Φ_obs) and ρ(Φ_ctl) of the cyclic sequence with one common dwell time per entry.

    Parameters
    ----------
    analysis : Analysis
        Of a switching topology.
    dwell : ndarray, shape (G,)
        Common dwell times to evaluate (s).
    """
    sched = analysis.topology.schedule
    dwell = np.asarray(dwell, dtype=float)
    grid = np.repeat(dwell[:, None], len(sched.sequence), axis=1)
    obs, ctl = _transitions(analysis.graphs, sched.sequence, L_s, K_s, grid)
    rho_obs, rho_ctl = _radius(_period_product(obs)), _radius(_period_product(ctl))
    return DwellMap(dwell, rho_obs, rho_ctl, stable_ranges(dwell, (rho_obs < 1) & (rho_ctl < 1)))


def stable_ranges(grid: np.ndarray, ok: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Closed ranges of ``grid`` over which ``ok`` holds."""
    out = []
    for good, run in itertools.groupby(range(grid.size), key=lambda i: ok[i]):
        idx = list(run)
        if good:
            out.append((float(grid[idx[0]]), float(grid[idx[-1]])))
    return tuple(out)
