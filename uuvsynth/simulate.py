"""Stage 7 — closed-loop simulation of a fleet: plant, DESO (55)–(56), laws (57)/(74) and (101).

The fleet state is one array shaped ``[vehicle, channel, component]`` = ``(N, 5, k)``:
component 0 is the output ``p_i = η_i``, component 1 the plant's velocity (``v_i`` for the double
integrator (49), body rates ``ν_i`` for the 5-DOF vehicle), and with the DESO components 2–4 are
``p̂_i, v̂_i, d̂_i``. Graph terms are one product with H (dense for small fleets, sparse CSR for large
ones), so no Python loop runs over vehicles.

Integration is fixed-step RK4. Switching instants and disturbance steps lie on the time grid (the
input is rejected otherwise); within a step the active mode and every step term are those of the
step's start, so a switch is never smeared across RK4 stages.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from .config import N_DOF, DisturbanceTerm, Topology, VerifySettings
from .errors import ConfigError, SimulationError
from .models import (COS_THETA_MIN, NOMINAL, ForceTerms, Kinematics, Plant, acceleration, feedback_linearization,
                     output_acceleration)
from .synthesis import Gains
from .topology import Graph

DENSE_LIMIT = 256  # up to this many followers H is applied as a dense matrix (faster for small N)
GRID_TOL = 1e-6  # relative: how close τ/dt must be to an integer for an instant to lie on the grid

# Default scenario (SPEC B4) [CHOICE]
LEADER_P0 = np.array([5.0, 5.0, 5.0, 0.0, 0.0])  # m, m, m, rad, rad
LEADER_V0 = np.array([0.5, 0.3, 0.05, 0.0, 0.02])  # m/s, rad/s


# --------------------------------------------------------------------------------------------------
# Inputs: disturbance, schedule, initial state
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Disturbance:
    """Lumped output-space disturbance ``d_i(t)`` (m/s², rad/s²) as constant, step and sine parts.

    ``value(t, t_left) = constant + Σ_{t_s ≤ t_left} step + Σ a sin(ω t + φ)``, each part (N, 5);
    step parts switch on at the start of the grid step containing ``t_s`` (``t_left``).
    """

    constant: np.ndarray
    steps: tuple[tuple[float, np.ndarray], ...] = ()
    sines: tuple[tuple[float, float, np.ndarray], ...] = ()

    def value(self, t: float, t_left: float) -> np.ndarray:
        d = self.constant.copy()
        for t_s, a in self.steps:
            if t_left >= t_s:
                d += a
        for omega, phase, a in self.sines:
            d += np.sin(omega * t + phase) * a
        return d

    @property
    def step_times(self) -> tuple[float, ...]:
        return tuple(t for t, _ in self.steps)


def paper_disturbance(n: int) -> Disturbance:
    """Profile (98) of SPEC B4: ``s_i c_1`` before 15 s, ``s_i c_2`` after, plus a slow sine."""
    s = 1.0 + 0.25 * np.arange(n)[:, None]  # s_i = 1 + 0.25 (i − 1)
    c1 = np.array([0.20, 0.15, 0.10, 0.02, 0.02])
    c2 = np.array([-0.10, 0.25, -0.15, -0.03, 0.03])
    sine = 0.05 * np.array([1.0, 1.0, 1.0, 0.2, 0.2])
    return Disturbance(constant=s * c1, steps=((15.0, s * (c2 - c1)),), sines=((0.5, 0.0, np.tile(sine, (n, 1))),))


def custom_disturbance(terms: tuple[DisturbanceTerm, ...], n: int) -> Disturbance:
    """Sum of the YAML terms of ``verify.disturbance`` (constant, step, sinusoid)."""
    constant, steps, sines = np.zeros((n, N_DOF)), [], []
    for term in terms:
        a = np.zeros((n, N_DOF))
        rows = slice(None) if term.followers is None else list(term.followers)
        a[rows] = term.value
        if term.kind == "constant":
            constant += a
        elif term.kind == "step":
            steps.append((term.time, a))
        else:
            sines.append((term.frequency, term.phase, a))
    return Disturbance(constant, tuple(steps), tuple(sines))


def disturbance_for(settings: VerifySettings, n: int) -> Disturbance:
    if settings.disturbance == "paper":
        return paper_disturbance(n)
    if settings.disturbance == "none":
        return Disturbance(np.zeros((n, N_DOF)))
    return custom_disturbance(settings.disturbance, n)


def _grid_steps(tau: float, dt: float, what: str) -> int:
    k = tau / dt
    if abs(k - round(k)) > GRID_TOL * max(1.0, k) or round(k) < 1:
        raise ConfigError(f"verify.dt: {what} ({tau:g} s) is not a whole number of time steps of {dt:g} s; "
                          "choose a dt that divides it")
    return int(round(k))


def mode_signal(topology: Topology, n_steps: int, dt: float, seed: int) -> np.ndarray:
    """Index of the active mode for each of ``n_steps`` grid steps (SPEC B1 schedule).

    Cyclic schedules repeat the sequence; random ones draw each next entry uniformly (seeded).
    """
    sched = topology.schedule
    if sched is None:
        return np.zeros(n_steps, dtype=np.int64)
    lengths = np.array([_grid_steps(t, dt, f"dwell of schedule entry {k}") for k, t in enumerate(sched.dwell)])
    seq = np.array(sched.sequence)
    reps = int(np.ceil(n_steps / lengths.min())) + 1  # enough entries in the worst case
    if sched.order == "cyclic":
        entries = np.resize(np.arange(seq.size), reps)
    else:
        entries = np.random.default_rng(seed).integers(seq.size, size=reps)
    return np.repeat(seq[entries], lengths[entries])[:n_steps]


@dataclass(frozen=True)
class InitialState:
    """Follower outputs at t = 0 (SPEC B4): positions uniform in [0, 10]³ m, θ = 0, ψ ~ U[−0.5, 0.5]."""

    p: np.ndarray  # (N, 5)

    @classmethod
    def default(cls, n: int, seed: int) -> "InitialState":
        rng = np.random.default_rng(seed)
        p = np.zeros((n, N_DOF))
        p[:, :3] = rng.uniform(0.0, 10.0, size=(n, 3))
        p[:, 4] = rng.uniform(-0.5, 0.5, size=n)
        return cls(p)


# --------------------------------------------------------------------------------------------------
# Trajectory
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Trajectory:
    """Recorded closed-loop run. Time axis first; then ``[vehicle, channel]``.

    Attributes
    ----------
    model : {"linear", "nonlinear"}
    law : {"deso", "baseline"}
    t : ndarray, shape (S,)
        Sample times (s).
    mode : ndarray of int, shape (S,)
        Active mode index at each sample.
    p, v : ndarray, shape (S, N, 5)
        Outputs η_i (m, rad) and earth-frame rates ``v_i = J(η_i) ν_i`` (m/s, rad/s).
    d : ndarray, shape (S, N, 5)
        Lumped disturbance actually felt, ``η̈ − u`` (m/s², rad/s²).
    u : ndarray, shape (S, N, 5)
        Virtual input of (49).
    x_hat : ndarray, shape (S, N, 5, 3) or None
        DESO estimates ``[p̂, v̂, d̂]`` (law "deso").
    nu, tau : ndarray, shape (S, N, 5) or None
        Body rates and generalised forces (nonlinear model).
    p0, v0 : ndarray, shape (S, 5)
        Leader output and velocity.
    offsets : ndarray, shape (N, 5)
        Formation offsets r_i.
    """

    model: str
    law: str
    t: np.ndarray
    mode: np.ndarray
    p: np.ndarray
    v: np.ndarray
    d: np.ndarray
    u: np.ndarray
    x_hat: np.ndarray | None
    nu: np.ndarray | None
    tau: np.ndarray | None
    p0: np.ndarray
    v0: np.ndarray
    offsets: np.ndarray


# --------------------------------------------------------------------------------------------------
# Closed loop
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    """One closed loop to simulate: a plant model and a law."""

    model: str  # "linear" (double integrator (49)) or "nonlinear" (5-DOF vehicle)
    law: str  # "deso" ((55)–(57)) or "baseline" ((101))

    @property
    def label(self) -> str:
        return f"{self.model} model, {'DESO' if self.law == 'deso' else 'baseline (101)'}"


class _ClosedLoop:
    """Right-hand side of several runs integrated together.

    The runs are stacked along the vehicle axis (R runs × N followers rows) with a block-diagonal H,
    so one evaluation of the vehicle model serves all of them: for small fleets the cost of a step
    is the number of NumPy calls, not their size. Per-row masks select each run's plant and law.
    Every row carries DESO states; in baseline rows they are held constant (the law (101) has no
    observer, and an unused estimate must not overflow and stop a run it plays no part in).
    """

    def __init__(self, graphs: tuple[Graph, ...], gains: Gains, runs: tuple[Run, ...], plant: Plant,
                 nominal: Plant, offsets: np.ndarray, disturbance: Disturbance):
        n, R = graphs[0].n, len(runs)

        def rows(per_run) -> np.ndarray:  # one value per run to a column over the R·N stacked rows
            return np.repeat(np.asarray(per_run), n)[:, None]

        if n * R <= DENSE_LIMIT:
            self.H = [np.kron(np.eye(R), g.H.toarray()) for g in graphs]
        else:
            self.H = [sp.block_diag([g.H] * R, format="csr") for g in graphs]
        self.b = [np.tile(g.b, R)[:, None] for g in graphs]
        self.R = R
        self.nonlinear = rows([r.model == "nonlinear" for r in runs])
        self.deso = rows([r.law == "deso" for r in runs])
        self.any_nonlinear, self.all_nonlinear = bool(self.nonlinear.any()), bool(self.nonlinear.all())
        self.all_deso = bool(self.deso.all())
        self.plant, self.nominal = plant, nominal
        self.offsets = np.tile(offsets, (R, 1))
        self.disturbance = disturbance
        self.l1, self.l2, self.l3 = gains.L_s
        K = np.array([gains.K_s if r.law == "deso" else gains.baseline_K_s for r in runs])
        self.k1, self.k2 = rows(K[:, 0]), rows(K[:, 1])
        self.M = plant.params.M_diag
        # C, D, g are computed once per evaluation when plant and model share their coefficients.
        self.shared_terms = plant.params == nominal.params

    def select(self, nonlinear: np.ndarray, linear: np.ndarray) -> np.ndarray:
        if self.all_nonlinear:
            return nonlinear
        return np.where(self.nonlinear, nonlinear, linear) if self.any_nonlinear else linear

    def kinematics(self, X: np.ndarray) -> Kinematics | None:
        return Kinematics(X[:, :, 0]) if self.any_nonlinear else None

    def velocity(self, X: np.ndarray, kin: Kinematics | None) -> np.ndarray:
        """Earth-frame rates v_i: J(η)ν on the vehicle, the plant's own state on the double integrator."""
        return X[:, :, 1] if kin is None else self.select(kin.apply(X[:, :, 1]), X[:, :, 1])

    def control(self, X: np.ndarray, v: np.ndarray, mode: int, p0: np.ndarray) -> np.ndarray:
        """u of (57) (estimates, minus d̂) in DESO rows, of (101) (true relative state) in baseline rows."""
        H, b = self.H[mode], self.b[mode]
        p = np.where(self.deso, X[:, :, 2], X[:, :, 0])
        v = np.where(self.deso, X[:, :, 3], v)
        e_p = H @ (p - self.offsets) - b * p0  # Σ_j a_ij (x_i − x_j) + b_i (x_i − x_0), position part
        e_v = H @ v - b * LEADER_V0
        return self.k1 * e_p + self.k2 * e_v - self.deso * X[:, :, 4]

    def plant_rates(self, X: np.ndarray, kin: Kinematics | None, v: np.ndarray, u: np.ndarray, d: np.ndarray):
        """(η̇, v̇ or ν̇, τ) for input u and output-space disturbance d; τ is None without vehicles."""
        linear_dv = u + d  # (49)
        if kin is None:
            return v, linear_dv, None
        eta, nu = X[:, :, 0], X[:, :, 1]
        terms = ForceTerms.of(self.nominal.params, eta, nu)
        tau = feedback_linearization(self.nominal, eta, nu, u, kin, terms)
        tau_d = self.M * kin.inverse_apply(d)  # d enters the vehicle as τ_d = M J⁻¹ d (SPEC B4)
        nu_dot = acceleration(self.plant, eta, nu, tau + tau_d, terms if self.shared_terms else None)
        return v, self.select(nu_dot, linear_dv), tau

    def rates(self, t: float, t_left: float, X: np.ndarray, mode: int, full: bool = False):
        p0 = LEADER_P0 + LEADER_V0 * t
        kin = self.kinematics(X)
        v = self.velocity(X, kin)
        u = self.control(X, v, mode, p0)
        d = self.disturbance.value(t, t_left)
        dX = np.empty_like(X)
        dX[:, :, 0], dX[:, :, 1], tau = self.plant_rates(X, kin, v, u, np.tile(d, (self.R, 1)))
        # DESO (55)–(56): ζ = H (p̂ − p), x̂̇ = A x̂ + B u − L ζ
        zeta = self.H[mode] @ (X[:, :, 2] - X[:, :, 0])
        dX[:, :, 2] = X[:, :, 3] - self.l1 * zeta
        dX[:, :, 3] = X[:, :, 4] + u - self.l2 * zeta
        dX[:, :, 4] = -self.l3 * zeta
        if not self.all_deso:
            dX[:, :, 2:] *= self.deso[:, :, None]
        if not full:
            return dX
        return dX, v, u, tau


def simulate(topology: Topology, graphs: tuple[Graph, ...], gains: Gains, *, model: str = "linear",
             law: str = "deso", **kwargs) -> Trajectory:
    """Run one closed loop (see :func:`simulate_runs` for the parameters)."""
    return simulate_runs(topology, graphs, gains, (Run(model, law),), **kwargs)[0]


def simulate_runs(topology: Topology, graphs: tuple[Graph, ...], gains: Gains, runs: tuple[Run, ...], *,
                  settings: VerifySettings | None = None, plant: Plant | None = None, nominal: Plant = NOMINAL,
                  initial: InitialState | None = None, record_dt: float = 0.01,
                  progress: Callable[[float], None] | None = None) -> list[Trajectory]:
    """Run closed loops with fixed-step RK4, all on the same time grid, and record them.

    Parameters
    ----------
    topology : Topology
        Followers, schedule and formation offsets.
    graphs : tuple of Graph
        Graph matrices of the topology's modes (:func:`uuvsynth.topology.topology_graphs`).
    gains : Gains
    runs : tuple of Run
        Plant model and law of each run; all share the schedule, disturbance and initial state.
    settings : VerifySettings, optional
        Duration, dt, seed and disturbance; the topology's ``verify:`` section by default.
    plant : Plant, optional
        True vehicle; by default the nominal one with C, D, g scaled by ``settings.uncertainty``.
    nominal : Plant
        Model used by the feedback linearisation.
    initial : InitialState, optional
        Default: the seeded scenario of SPEC B4.
    record_dt : float
        Sampling interval of the recorded trajectories (s); rounded to a whole number of steps.
    progress : callable, optional
        Called with the completed fraction, about a hundred times.

    Returns
    -------
    list of Trajectory
        One per run, in order.

    Raises
    ------
    SimulationError
        Pitch near ±90° (|cos θ| < COS_THETA_MIN) or a non-finite state.
    ConfigError
        Dwell times or disturbance steps not on the time grid.
    """
    s = settings or topology.verify
    n, R = topology.n_followers, len(runs)
    plant = plant or Plant.uncertain(s.uncertainty)
    dt = s.dt
    n_steps = _grid_steps(s.duration, dt, "verify.duration")
    disturbance = disturbance_for(s, n)
    for t_s in disturbance.step_times:
        if 0 < t_s < s.duration:
            _grid_steps(t_s, dt, "a disturbance step time")
    modes = mode_signal(topology, n_steps, dt, s.seed)
    offsets = np.array(topology.formation, dtype=float)
    loop = _ClosedLoop(graphs, gains, tuple(runs), plant, nominal, offsets, disturbance)
    nonlinear_rows = np.flatnonzero(loop.nonlinear[:, 0])

    initial = initial or InitialState.default(n, s.seed)
    X = np.zeros((R * n, N_DOF, 5))
    X[:, :, 0] = X[:, :, 2] = np.tile(initial.p, (R, 1))  # p̂ = p, v̂ = 0, d̂ = 0 (SPEC B4)

    every = max(1, int(round(record_dt / dt)))
    samples = np.arange(0, n_steps + 1, every)
    if samples[-1] != n_steps:
        samples = np.r_[samples, n_steps]
    S = samples.size
    recorded = ("p", "v", "d", "u") + (("nu", "tau") if loop.any_nonlinear else ())
    rec = {k: np.empty((S, R * n, N_DOF)) for k in recorded}
    rec_x = np.empty((S, R * n, N_DOF, 3))

    def where(i: int) -> str:
        return f"{runs[i // n].label}, follower {topology.followers[i % n]}"

    def check_finite(k: int) -> None:
        if not np.all(np.isfinite(X)):
            i = int(np.flatnonzero(~np.isfinite(X).all(axis=(1, 2)))[0])
            raise SimulationError(f"{where(i)}: the state became non-finite at t = {k * dt:.3f} s "
                                  "(the closed loop diverged)")

    def record(j: int, k: int) -> None:
        t = k * dt
        check_finite(k)
        dX, v, u, tau = loop.rates(t, t, X, modes[min(k, n_steps - 1)], full=True)
        rec["p"][j], rec["v"][j], rec["u"][j] = X[:, :, 0], v, u
        if tau is not None:
            rec["nu"][j], rec["tau"][j] = X[:, :, 1], tau
        rec_x[j] = X[:, :, 2:5]
        # Lumped disturbance felt, η̈ − u, from the plant itself (honest under model mismatch).
        eta_ddot = dX[:, :, 1]
        if loop.any_nonlinear:
            eta_ddot = loop.select(output_acceleration(X[:, :, 0], X[:, :, 1], dX[:, :, 1]), dX[:, :, 1])
        rec["d"][j] = eta_ddot - u

    def check_pitch(k: int) -> None:
        c = np.abs(np.cos(X[nonlinear_rows, 3, 0]))
        if not c.min() >= COS_THETA_MIN:  # also true for NaN: tell divergence from the singularity
            check_finite(k)
            i = int(nonlinear_rows[np.argmin(c)])
            raise SimulationError(
                f"{where(i)}: pitch reached {np.degrees(X[i, 3, 0]):.1f}° at t = {k * dt:.3f} s "
                f"(|cos θ| < {COS_THETA_MIN}): the feedback linearisation is singular at ±90°; "
                "reduce the pitch disturbance or the gains"
            )

    h, next_sample = dt, 0
    report_every = max(1, n_steps // 100)
    # A diverging run overflows; that is detected and reported, so NumPy need not warn about it.
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(n_steps + 1):
            if k == samples[next_sample]:
                record(next_sample, k)
                next_sample += 1
            if k == n_steps:
                break
            t, mode = k * h, modes[k]
            k1 = loop.rates(t, t, X, mode)
            k2 = loop.rates(t + h / 2, t, X + (h / 2) * k1, mode)
            k3 = loop.rates(t + h / 2, t, X + (h / 2) * k2, mode)
            k4 = loop.rates(t + h, t, X + h * k3, mode)
            X = X + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
            if nonlinear_rows.size:
                check_pitch(k + 1)
            if progress is not None and (k + 1) % report_every == 0:
                progress((k + 1) / n_steps)

    t_rec = samples * dt
    out = []
    for r, run in enumerate(runs):
        sl = slice(r * n, (r + 1) * n)
        vehicle = run.model == "nonlinear"
        out.append(Trajectory(
            model=run.model, law=run.law, t=t_rec, mode=modes[np.minimum(samples, n_steps - 1)],
            p=rec["p"][:, sl], v=rec["v"][:, sl], d=rec["d"][:, sl], u=rec["u"][:, sl],
            x_hat=rec_x[:, sl] if run.law == "deso" else None,
            nu=rec["nu"][:, sl] if vehicle else None, tau=rec["tau"][:, sl] if vehicle else None,
            p0=LEADER_P0 + LEADER_V0 * t_rec[:, None], v0=np.tile(LEADER_V0, (t_rec.size, 1)), offsets=offsets,
        ))
    return out
