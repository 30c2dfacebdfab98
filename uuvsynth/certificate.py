"""Stage 5 — certificate of a design, recomputed in NumPy without trusting the solver (SPEC A7).

Checks, each kept with its value and limit:

1. ``P ≻ 0``, ``X ≻ 0`` and the balanced LMI matrices rebuilt from the returned numbers have largest
   eigenvalue ≤ −ε/2 (A7.1);
2. for every mode and every eigenvalue λ > 0 of ``H_σ``: ``max Re eig(A_s − λ L_s C_s) ≤ −α_o`` and
   ``max Re eig(A_0s + λ B_0s K_s) ≤ −α_c`` (A7.2); zero eigenvalues are listed with their nodes;
3. Assumption 2 (fixed) or 3 (switching) (A7.3);
4. cyclic schedules: spectral radius of the one-period monodromy matrices, ``ρ(Φ_obs) < 1`` and
   ``ρ(Φ_ctl) < 1`` (A7.4) — the exact test; joint connectivity alone does not imply it.
   Random-order schedules have no exact test; they get a sufficient one (every product of
   ``m`` dwell intervals contracts in the 2-norm, a bound on the joint spectral radius), and
   otherwise statistical evidence from ``verify`` (A7.5).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla

from .config import DesignSettings, Topology
from .errors import SolverError
from .spectra import Analysis, analyze, check_assumptions
from .synthesis import A_0s, A_s, B_0s, C_s, LmiResult, Synthesis, lift, lmi_matrix, synthesize
from .topology import Graph

EIG_TOL = 1e-8  # (1/s) slack on the decay-rate checks: rounding of eig on well-conditioned 3×3 blocks
LIFT_TOL = 1e-6  # relative deviation allowed between the full-formulation gains and L_s ⊗ I_5
JSR_PRODUCTS = 4096  # most products the all-orders bound of a random schedule may enumerate


@dataclass(frozen=True)
class Check:
    """One certificate check: ``value`` compared against ``limit``."""

    name: str
    value: float
    limit: float
    passed: bool
    detail: str = ""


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


@dataclass(frozen=True)
class Certificate:
    """Verdict on a design with every check and why it failed.

    Attributes
    ----------
    certified : bool
    reasons : tuple of str
        One line per failed check.
    checks : tuple of Check
    monodromy : Monodromy or None
        For cyclic schedules.
    notes : tuple of str
        What the user should know though nothing failed (inaccurate solve accepted, zero eigenvalues).
    """

    certified: bool
    reasons: tuple[str, ...]
    checks: tuple[Check, ...]
    monodromy: Monodromy | None
    notes: tuple[str, ...]


@dataclass(frozen=True)
class Design:
    """A topology's analysis, the synthesised gains and their certificate."""

    analysis: Analysis
    synthesis: Synthesis
    certificate: Certificate

    @property
    def exit_code(self) -> int:
        """0 certified, 1 not certified (SPEC B3)."""
        return 0 if self.certificate.certified else 1


# --------------------------------------------------------------------------------------------------
# Closed-loop matrices
# --------------------------------------------------------------------------------------------------


def observer_blocks(L_s: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``A_s − λ L_s C_s`` for each λ, shape (len(lam), 3, 3) — the decoupled (65)."""
    return A_s[None] - np.asarray(lam)[:, None, None] * np.outer(L_s, C_s[0])[None]


def controller_blocks(K_s: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """``A_0s + λ B_0s K_s`` for each λ, shape (len(lam), 2, 2) — the decoupled (66)."""
    return A_0s[None] + np.asarray(lam)[:, None, None] * np.outer(B_0s[:, 0], K_s)[None]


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
        obs.append(sla.expm(observer_error_matrix(H, L_s)[None] * tau))
        ctl.append(sla.expm(controller_error_matrix(H, K_s)[None] * tau))
    return obs, ctl


def _period_product(factors: list[np.ndarray]) -> np.ndarray:
    """Π_{k=M..1} factors[k] (the first entry acts first), batched over the leading axis."""
    out = factors[0]
    for F in factors[1:]:
        out = F @ out
    return out


def monodromy(analysis: Analysis, L_s: np.ndarray, K_s: np.ndarray) -> Monodromy:
    """Exact one-period test of a cyclic schedule (A7.4).

    ``Φ_obs = Π_{k=M..1} expm((I_N ⊗ A_s − H_σk ⊗ L_s C_s) τ_k)``, likewise ``Φ_ctl``; the full error
    system is block triangular, so these two radii decide its stability.
    """
    sched = analysis.topology.schedule
    dwell = np.asarray(sched.dwell)[None, :]
    obs, ctl = _transitions(analysis.graphs, sched.sequence, L_s, K_s, dwell)
    return Monodromy(
        rho_obs=float(_radius(_period_product(obs))[0]),
        rho_ctl=float(_radius(_period_product(ctl))[0]),
        period=sched.period,
    )


def all_orders_bound(analysis: Analysis, L_s: np.ndarray, K_s: np.ndarray) -> tuple[float, float, int]:
    """Upper bound on the joint spectral radius of the schedule's transition matrices (random order).

    For the longest product length ``m`` with ``M^m ≤ JSR_PRODUCTS``, returns
    ``max ‖Π‖₂^(1/m)`` over all products of ``m`` entries, for the observer and the tracking error,
    and ``m``. A value below 1 proves convergence for every order of the entries; above 1 proves
    nothing.
    """
    sched = analysis.topology.schedule
    obs, ctl = _transitions(analysis.graphs, sched.sequence, L_s, K_s, np.asarray(sched.dwell)[None, :])
    entries = len(sched.sequence)
    m = max(1, int(np.floor(np.log(JSR_PRODUCTS) / np.log(max(entries, 2)))))
    bounds = []
    for mats in (np.stack([o[0] for o in obs]), np.stack([c[0] for c in ctl])):
        prods = mats
        for _ in range(m - 1):  # all products of length m, built by one more factor at a time
            prods = (mats[:, None] @ prods[None]).reshape(-1, *mats.shape[1:])
        bounds.append(float(np.max(np.linalg.norm(prods, ord=2, axis=(1, 2))) ** (1.0 / m)))
    return bounds[0], bounds[1], m


def dwell_map(analysis: Analysis, L_s: np.ndarray, K_s: np.ndarray, dwell: np.ndarray) -> DwellMap:
    """ρ(Φ_obs) and ρ(Φ_ctl) of the cyclic sequence with one common dwell time per entry.

    Parameters
    ----------
    dwell : ndarray, shape (G,)
        Common dwell times to evaluate (s).
    """
    sched = analysis.topology.schedule
    dwell = np.asarray(dwell, dtype=float)
    grid = np.repeat(dwell[:, None], len(sched.sequence), axis=1)
    obs, ctl = _transitions(analysis.graphs, sched.sequence, L_s, K_s, grid)
    rho_obs, rho_ctl = _radius(_period_product(obs)), _radius(_period_product(ctl))
    ok = (rho_obs < 1) & (rho_ctl < 1)
    stable = []
    for good, run in itertools.groupby(range(dwell.size), key=lambda i: ok[i]):
        idx = list(run)
        if good:
            stable.append((float(dwell[idx[0]]), float(dwell[idx[-1]])))
    return DwellMap(dwell, rho_obs, rho_ctl, tuple(stable))


# --------------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------------


def _lmi_checks(r: LmiResult) -> list[Check]:
    label = f"{r.name} LMI {r.equation}"
    F = lmi_matrix(r.Y, r.A, r.S, r.lambda0, r.alpha, r.gamma, r.scaling, r.block_scale)
    worst = float(np.linalg.eigvalsh((F + F.T) / 2)[-1])
    pd = float(np.linalg.eigvalsh(r.Y)[0])
    sym = "P" if r.name == "observer" else "X"
    return [
        Check(f"{sym} positive definite", pd, 0.0, pd > 0, f"smallest eigenvalue of {sym}"),
        Check(f"{label} residual", worst, -r.margin / 2, worst <= -r.margin / 2,
              "largest eigenvalue of the balanced LMI matrix rebuilt in NumPy"),
    ]


def _margin_checks(analysis: Analysis, syn: Synthesis) -> list[Check]:
    checks = []
    s = syn.settings
    for mode in analysis.modes:
        lam = mode.positive
        if lam.size == 0:
            continue
        for label, blocks, alpha in (
            ("observer", observer_blocks(syn.L_s, lam), s.alpha_o),
            ("controller", controller_blocks(syn.K_s, lam), s.alpha_c),
        ):
            re = np.max(np.linalg.eigvals(blocks).real, axis=1)
            k = int(np.argmax(re))
            value = float(re[k])
            # Decay at least α (up to EIG_TOL) and strictly stable even when α = 0.
            passed = value <= -alpha + EIG_TOL and value < 0
            checks.append(Check(
                f"{label} decay, mode {mode.name}", value, -alpha, passed,
                f"max Re eig over {lam.size} eigenvalues λ > 0; worst at λ = {lam[k]:.6g}",
            ))
    return checks


def _lift_checks(syn: Synthesis) -> list[Check]:
    if syn.settings.formulation != "full":
        return []
    out = []
    for name, full, chan in (("L", syn.L, syn.L_s[:, None]), ("K", syn.K, syn.K_s[None, :])):
        dev = float(np.linalg.norm(full - lift(chan)) / np.linalg.norm(full))
        out.append(Check(f"full {name} equals {name}_s ⊗ I_5", dev, LIFT_TOL, dev <= LIFT_TOL,
                         "relative Frobenius deviation"))
    return out


def certify(analysis: Analysis, syn: Synthesis) -> Certificate:
    """Run every check of SPEC A7 on a synthesis, in NumPy.

    Raises
    ------
    SolverError
        An LMI came back ``optimal_inaccurate`` and its independent check failed (exit 3).
    """
    top = analysis.topology
    checks: list[Check] = []
    notes: list[str] = []
    for r in (syn.observer, syn.controller):
        lmi = _lmi_checks(r)
        if r.status != "optimal":
            if not all(c.passed for c in lmi):
                bad = next(c for c in lmi if not c.passed)
                raise SolverError(
                    f"{top.source}: {r.name} LMI {r.equation}: solver status '{r.status}' and the "
                    f"independent check fails ({bad.name} = {bad.value:.3g}, limit {bad.limit:.3g}); "
                    "tighten design.tolerance or change the solver"
                )
            notes.append(f"{r.name} LMI: solver status '{r.status}', accepted because the NumPy check passed")
        checks += lmi
    checks += _lift_checks(syn)
    checks += _margin_checks(analysis, syn)
    a = analysis.assumption
    checks.append(Check(a.name, a.lambda_min, 0.0, a.holds,
                        "smallest eigenvalue of " + ("H" if top.schedule is None else "the sum of H over one cycle")
                        + (f"; unreachable: {', '.join(a.unreachable)}" if a.unreachable else "")))
    for mode in analysis.modes:
        for c in mode.components:
            if not c.pinned:
                notes.append(f"mode {mode.name}: eigenvalue 0 on component {{{', '.join(c.names)}}} "
                             "(not reached by the leader in this mode)")

    mono = None
    sched = top.schedule
    if sched is not None and sched.order == "cyclic":
        mono = monodromy(analysis, syn.L_s, syn.K_s)
        for name, rho, rate in (("obs", mono.rho_obs, mono.rate_obs), ("ctl", mono.rho_ctl, mono.rate_ctl)):
            checks.append(Check(f"monodromy rho_{name}", rho, 1.0, rho < 1.0,
                                f"one period {mono.period:g} s, rate {rate:.4g} 1/s"))
    elif sched is not None:
        b_obs, b_ctl, m = all_orders_bound(analysis, syn.L_s, syn.K_s)
        for name, b in (("obs", b_obs), ("ctl", b_ctl)):
            checks.append(Check(f"all-orders bound {name}", b, 1.0, b < 1.0,
                                f"max ‖product of {m} transitions‖₂^(1/{m}) (sufficient, not exact)"))
        notes.append("random-order schedule: no exact test; the all-orders bound is sufficient only, "
                     "and `uuvsynth verify` gives statistical evidence")

    reasons = tuple(f"{c.name}: {c.value:.6g} does not meet the limit {c.limit:.6g}" for c in checks if not c.passed)
    return Certificate(not reasons, reasons, tuple(checks), mono, tuple(notes))


def design(topology: Topology, settings: DesignSettings | None = None) -> Design:
    """Analyse, synthesise and certify: the whole of ``uuvsynth design`` without files.

    Parameters
    ----------
    topology : Topology
    settings : DesignSettings, optional
        Overrides the topology's ``design:`` section.

    Raises
    ------
    TopologyError
        Assumption 2 or 3 fails (nothing to design for).
    InfeasibleError, SolverError
    """
    if settings is not None:
        topology = replace(topology, design=settings)
    analysis = analyze(topology)
    check_assumptions(analysis)
    syn = synthesize(analysis.lambda0, topology.design, switching=topology.switching)
    return Design(analysis, syn, certify(analysis, syn))
