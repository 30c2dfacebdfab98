"""study — design for the network: gains certified for the network ``verify`` flies (``design.for_network``).

The idealised LMIs place every pole left of −α at λ₀; on a sampled, delayed acoustic network such
gains are usually too fast and the network certificate (:mod:`uuvsynth.certificate.network`) rejects them. This
stage searches a deterministic grid of candidates and returns the best one that is certified for
the network.

Search space
------------
* the LMI family: the file's own ``design:`` and ``(α_o, α_c) ∈ LMI_DECAYS`` at the file's γ and at
  ``LMI_GAMMA``, certified as ``design`` certifies them (:func:`uuvsynth.certificate.checks.certify`);
* pole placement at λ₀, for the slow poles the LMIs cannot reach (their minimum-gain solutions sit
  on the decay bound at large γ, and grow with it): observer ``A_s − λ₀ L_s C_s`` with a triple pole
  at −a, controller ``A_0s + λ₀ B_0s K_s`` with a double pole at −c::

      L_s = [3a, 3a², a³] / λ₀,        K_s = [−c², −2c] / λ₀      (K of (101) the same, as (102) = (63))

  over ``a ∈ OBSERVER_POLES``, ``c ∈ CONTROLLER_POLES``. Such gains stay Hurwitz for every
  eigenvalue λ ≥ λ₀ of every mode: the observer's ``s³ + λl₁s² + λl₂s + λl₃`` has positive
  coefficients and Routh's condition ``λl₁ · λl₂ > λl₃ ⇔ λ l₁l₂ > l₃ ⇔ 9 λ/λ₀ > 1`` holds from λ₀ on
  (it is monotone in λ); the controller's ``s² + (2c λ/λ₀) s + c² λ/λ₀`` has positive coefficients.
  Their decay rates are not assumed: the certificate from the numbers
  (:func:`uuvsynth.certificate.recertify.certify_analysis`: decay at every eigenvalue of every mode, the
  assumption, the exact monodromy of a cyclic schedule) computes the achieved ones, and those are
  the ``alpha_o``, ``alpha_c`` the gains file records and ``certify --gains`` re-checks.

Constraints
-----------
* the certificate from the numbers passes;
* ``ρ_net^(duration / period) ≤ CONTRACTION``: the error contracts at least 100-fold over
  ``verify.duration`` (ρ_net of the law (57) on the declared network, packets without loss);
* with actuator limits, per DOF ``k σ_u + peak |u|`` of the deterministic run (its second half)
  within ``accel_limit`` (the linear model; the presets' ``accel_limit`` is ``τ_max / M``, the
  vehicle's own bound). ``σ_u`` is exact: the periodic Lyapunov covariance of the lifted loop
  (:func:`uuvsynth.certificate.network.predicted_noise`), its worst time and vehicle. The deterministic peak is
  over the run's second half: the start transient (the DESO's velocity and disturbance estimates
  start from zero, far from the vehicles') saturates any design briefly and is left to verify's ``saturation_fraction``.
  ``k = sqrt(2 ln(n / EXCEED))`` with ``n`` the run's sensing samples times its followers: by the
  union bound over them (``P(|Z| > k) ≤ e^{−k²/2}``), a run exceeds it with probability ≤ 1 %
  (about 4.9σ for 60 s at 10 Hz and three followers). 3σ is not a peak bound: over a run of
  thousands of samples the noise passes it almost surely (3.5σ in 50 seeds of the test config).

Objective
---------
The predicted e_p: the noise RMS of the periodic Lyapunov prediction plus the *worst* e_p of the
second half of a *short linear run* — verify's own simulator on the linear model, with the file's
disturbance, leader motion, start spread (the file's seed) and network, no noise, no loss, no
actuator limits, on the same event grid at a step up to 10 times the file's ``dt`` (at most
``COARSE_MAX``) (every event instant stays on the grid; the poles searched are slow, ≤ 2 1/s). The
worst of the second half, not verify's final-window mean: a slowly varying current makes the
deterministic error swing over tens of seconds, and a search that scored the final two seconds
would pick gains whose last window happens to land on a lucky phase. Both terms are the worst
vehicle's; their sum bounds the RMS of the sum, so the prediction is an upper estimate of verify's
e_p. Runs are the costly part: candidates are run in order of their noise RMS (a lower bound of the
objective) and a candidate whose bound reaches the best objective found is not run (``pruned``),
so no candidate left out could have won.

Refinement
----------
The grid's best pole point is then refined by hill-climbing on the finer step ``2^(1/4)``: its 8
neighbours (a, c) × {2^(−1/4), 1, 2^(1/4)} are screened and run the same way, and the search moves
to the best of them while one improves, at most ``REFINE_MOVES`` times. The chosen point is
therefore at least as good as each of its neighbours at the finest step (and as every grid point).
The budget (``design.budget``, s) stops the search earlier; it then says so, and the result is the
best of what was run.

The same search of the same file is not run twice: its result is kept (:mod:`uuvsynth.io.cache`) and
reused while the topology's settings, the budget and this code are unchanged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..certificate.recertify import Deployed, certify_analysis
from ..certificate.verdict import add_network
from ..errors import ConfigError, InfeasibleError, SolverError, UuvsynthError
from ..io import cache
from ..lmi.channel import Gains

OBSERVER_POLES = tuple(0.025 * 2 ** (k / 2) for k in range(13))  # 1/s: 0.025 … 1.6, steps of √2
CONTROLLER_POLES = OBSERVER_POLES
LMI_DECAYS = ((0.0, 0.0), (0.02, 0.02), (0.05, 0.05), (0.1, 0.1), (0.25, 0.1), (0.5, 0.25), (1.0, 0.5),
              (2.0, 0.5))  # (α_o, α_c), 1/s
LMI_GAMMA = 0.01
CONTRACTION = 0.01  # the error must shrink at least this much over verify.duration
EXCEED = 0.01  # probability per run that the noise-driven input passes its bound (union bound)
COARSEN = (10, 5, 4, 2)  # step multiples tried for the deterministic run
COARSE_MAX = 0.02  # s: its largest step (RK4 where a step must be, on loops whose fastest poles are ~10 1/s)
REFINE = (2 ** 0.25,)  # the refinement's step factors on (a, c), finer than the grid's √2
REFINE_MOVES = 12  # moves per step at most (a search stopped by it says so: complete = False)
SEARCH_CACHE = "for_network"  # the cache's folder of searches (uuvsynth.io.cache)
CACHE_FOLLOWERS = 1000  # followers up to which a search's result (its analysis left out) is cached
DOF = ("X", "Y", "Z", "M", "N")
MOTION = ("surge", "sway", "heave", "pitch", "yaw")  # what each DOF's force or moment drives


class NotCertifiedError(UuvsynthError):
    """The search ran and no candidate is certified (exit 1, SPEC B3)."""

    exit_code = 1


@dataclass(frozen=True)
class Candidate:
    """One point of the search and how far it got.

    ``family`` is ``"poles"`` (``params``: observer pole a, controller pole c) or ``"lmi"``
    (α_o, α_c, γ). ``status``: ``chosen``, ``ok``, ``not certified``, ``rho`` (ρ_net above the
    contraction limit), ``peak`` (the peak-input bound fails), ``pruned`` (its noise RMS alone is
    beyond the best objective), ``budget`` (not run: the budget was spent).
    """

    family: str
    params: dict
    gains: Gains
    alpha_o: float
    alpha_c: float
    status: str
    rho: float | None = None
    noise: float | None = None  # predicted noise e_p RMS (m)
    u_sd: tuple[float, ...] | None = None
    e_p: float | None = None  # deterministic run's e_p (m)
    det_peak: tuple[float, ...] | None = None
    certificate: object = field(default=None, repr=False, compare=False)

    @property
    def objective(self) -> float:
        return math.inf if self.e_p is None else self.noise + self.e_p

    sigmas: float | None = None  # k of the bound k σ_u + deterministic peak (set when screened)

    @property
    def peak(self) -> np.ndarray | None:
        if self.det_peak is None or self.sigmas is None:
            return None
        return self.sigmas * np.asarray(self.u_sd) + np.asarray(self.det_peak)


@dataclass(frozen=True)
class NetworkDesign:
    """The outcome of the search: every candidate, the chosen one, and its full certificate.

    Attributes
    ----------
    analysis : Analysis
    candidates : tuple of Candidate
    chosen : Candidate or None
    certificate : Certificate or None
        Of the chosen gains, with the network certificate (margins and prediction included).
    rho_max : float
        The contraction limit on ρ_net per hyper-period.
    limit : ndarray (5,) or None
        The peak-input bound's limit per DOF (m/s², rad/s²).
    complete : bool
        False when the budget stopped the search.
    seconds : float
        How long the search took (when it ran).
    reason : str or None
        When nothing is certified: the binding constraint.
    reused : bool
        The result of an earlier search of the same file with the same search (:mod:`uuvsynth.io.cache`).
    """

    analysis: object
    candidates: tuple[Candidate, ...]
    chosen: Candidate | None
    certificate: object
    rho_max: float
    limit: np.ndarray | None
    complete: bool
    seconds: float
    budget: float
    reason: str | None = None
    reused: bool = False

    @property
    def gains(self) -> Gains:
        return self.chosen.gains

    def deployed(self, source: str = "design.for_network") -> Deployed:
        """The chosen gains with the decay rates they are certified for."""
        return Deployed(self.chosen.gains, self.chosen.alpha_o, self.chosen.alpha_c, source)

    @property
    def exit_code(self) -> int:
        return 0 if self.chosen is not None else 1

    @property
    def frontier(self) -> tuple[Candidate, ...]:
        """Run candidates within the constraints not beaten on both ρ_net and predicted e_p."""
        ok = sorted((c for c in self.candidates if c.status in ("ok", "chosen")), key=lambda c: (c.rho, c.objective))
        out: list[Candidate] = []
        for c in ok:
            if not out or c.objective < out[-1].objective:
                out.append(c)
        return tuple(out)


def pole_gains(a: float, c: float, lambda0: float) -> Gains:
    """Triple observer pole at −a, double controller pole at −c, both at λ₀ (module docstring)."""
    K = np.array([-c * c, -2.0 * c]) / lambda0
    return Gains(np.array([3.0 * a, 3.0 * a * a, a ** 3]) / lambda0, K, K)


def _pole_candidate(analysis, a: float, c: float) -> Candidate:
    G = pole_gains(a, c, analysis.lambda0)
    first = certify_analysis(analysis, Deployed(G, 0.0, 0.0, "for_network"))
    ao, ac = first.decay_obs or 0.0, first.decay_ctl or 0.0
    cert = certify_analysis(analysis, Deployed(G, ao, ac, "for_network")) if first.certified else first
    return Candidate("poles", {"observer_pole": a, "controller_pole": c}, G, ao, ac,
                     "ok" if cert.certified else "not certified", certificate=cert)


def _lmi_candidate(analysis, settings) -> Candidate | None:
    from ..certificate.checks import certify
    from ..lmi.synthesis import synthesize

    params = {"alpha_o": settings.alpha_o, "alpha_c": settings.alpha_c, "gamma": settings.gamma}
    try:
        syn = synthesize(analysis.lambda0, settings, switching=analysis.topology.switching)
        cert = certify(analysis, syn)
    except (InfeasibleError, SolverError):
        return None
    return Candidate("lmi", params, syn.gains, settings.alpha_o, settings.alpha_c,
                     "ok" if cert.certified else "not certified", certificate=cert)


def _coarse_dt(topology) -> float:
    """The largest step ``k · dt ≤ COARSE_MAX`` (k in COARSEN) on which every event of the run lies
    (:func:`uuvsynth.sim.simulation.event_grid`: sampling, broadcasts, their lags, the mode switches,
    disturbance steps) and its end."""
    from ..sim.inputs import disturbance_for
    from ..sim.simulation import event_grid

    s = topology.verify
    grid = event_grid(topology, s, disturbance_for(s, topology.n_followers), s.seed, 1)
    events = np.r_[grid.updates, grid.n_steps]
    for k in COARSEN:
        if k * s.dt <= COARSE_MAX and not np.any(events % k):
            return k * s.dt
    return s.dt


def _quiet(topology):
    """Verify's scenario without noise, loss and actuator limits, linear, on a coarser grid."""
    from ..io.scenario import ActuatorSettings

    s = topology.verify
    dt = _coarse_dt(topology)
    return replace(s, model="linear", baseline=False, runs=1, dt=dt, record_dt=max(s.record_dt, dt),
                   sensing=replace(s.sensing, noise=0.0, angle_noise=0.0), comms=replace(s.comms, loss=0.0),
                   actuators=ActuatorSettings())


def _run(topology, graphs, gains: Gains, quiet) -> tuple[float, tuple[float, ...]]:
    """The deterministic run's worst e_p and peak |u_k| per DOF over its second half.

    The worst, not verify's final-window mean: a slowly varying disturbance (a current at 0.1 rad/s,
    say) makes the error swing over tens of seconds, and the final two seconds may land on a lucky
    phase that another duration, or another start time, would not.
    """
    from ..sim.simulation import simulate

    tr = simulate(topology, graphs, gains, model="linear", settings=quiet)
    half = tr.t >= tr.t[-1] / 2
    peak = np.abs(tr.u[half]).max(axis=(0, 1))
    return float(tr.series.e_p[half].max()), tuple(float(x) for x in peak)


def sigmas(topology) -> float:
    """``k`` of the peak-input bound: ``sqrt(2 ln(n / EXCEED))``, n = sensing samples × followers."""
    s = topology.verify
    samples = s.duration * s.sensing.rate if s.sensing.rate else s.duration / s.dt
    return math.sqrt(2 * math.log(max(samples * topology.n_followers, 1.0) / EXCEED))


def _limit(topology) -> np.ndarray | None:
    from ..sim.actuators import resolve

    return resolve(topology.verify.actuators).accel_limit


@dataclass
class _Search:
    """What every candidate of one search is judged against (module docstring), and its clock."""

    topology: object
    graphs: tuple
    rho_max: float
    limit: np.ndarray | None
    sigmas: float
    quiet: object
    start: float
    budget: float
    complete: bool = True

    def screen(self, c: Candidate) -> Candidate:
        """ρ_net and the noise prediction (fractions of a second): the constraints that need no run."""
        from ..certificate.network import law_radius, predicted_noise

        if c.status != "ok":
            return c
        s = self.topology.verify
        r = law_radius(self.topology, self.graphs, c.gains, s, "deso")
        if not (r.rho is not None and r.stable and r.rho <= self.rho_max):
            return replace(c, status="rho", rho=r.rho)
        pn = predicted_noise(self.topology, self.graphs, c.gains, s)
        noise, u_sd = (0.0, (0.0,) * 5) if pn is None else (pn["e_p_rms"], tuple(pn["u_sd"]))
        c = replace(c, rho=r.rho, noise=noise, u_sd=u_sd, sigmas=self.sigmas)
        over = self.limit is not None and np.any(self.sigmas * np.asarray(u_sd) > self.limit)
        return replace(c, status="peak") if over else c

    def fly(self, c: Candidate, best: Candidate | None) -> Candidate:
        """The deterministic run of a screened candidate, unless its lower bound or the budget rules it out."""
        if c.status != "ok":
            return c
        if best is not None and c.noise >= best.objective:
            return replace(c, status="pruned")
        if time.perf_counter() - self.start > self.budget:
            self.complete = False
            return replace(c, status="budget")
        e_p, peak = _run(self.topology, self.graphs, c.gains, self.quiet)
        c = replace(c, e_p=e_p, det_peak=peak)
        return replace(c, status="peak") if self.limit is not None and np.any(c.peak > self.limit) else c


def _better(c: Candidate, best: Candidate | None) -> bool:
    return c.status == "ok" and (best is None or c.objective < best.objective)


def _grid(search: _Search, analysis) -> list[Candidate]:
    """The fixed grid, screened, then flown in order of its lower bound (the noise RMS)."""
    top = search.topology
    cands = [_pole_candidate(analysis, a, c) for a in OBSERVER_POLES for c in CONTROLLER_POLES]
    lmi = [top.design] + [replace(top.design, paper_strict=False, observer_decay=ao, controller_decay=ac, gamma=g)
                          for g in (top.design.gamma, LMI_GAMMA) for ao, ac in LMI_DECAYS]
    cands += [c for c in (_lmi_candidate(analysis, st) for st in dict.fromkeys(lmi)) if c is not None]
    cands = [search.screen(c) for c in cands]
    best = None
    for k in sorted((k for k, c in enumerate(cands) if c.status == "ok"), key=lambda k: (cands[k].noise, k)):
        cands[k] = search.fly(cands[k], best)
        best = cands[k] if _better(cands[k], best) else best
    return cands


def _refine(search: _Search, analysis, cands: list[Candidate]) -> list[Candidate]:
    """Hill-climb the pole family from its best grid point on the finer steps ``REFINE`` (module docstring):
    move to the best of the 8 neighbours while one improves. Should ``REFINE_MOVES`` moves not reach a
    point no neighbour beats, the search is marked incomplete."""
    def key(c: Candidate) -> tuple[float, float]:
        return round(c.params["observer_pole"], 12), round(c.params["controller_pole"], 12)

    seen = {key(c) for c in cands if c.family == "poles"}
    best = min((c for c in cands if c.status == "ok" and c.family == "poles"), key=lambda c: c.objective,
               default=None)
    for step in REFINE:
        for moves in range(REFINE_MOVES + 1):
            if best is None:
                return cands
            a, b = best.params["observer_pole"], best.params["controller_pole"]
            new = [_pole_candidate(analysis, a * step ** i, b * step ** j) for i in (-1, 0, 1) for j in (-1, 0, 1)
                   if (i, j) != (0, 0)]
            new = [search.screen(c) for c in new if key(c) not in seen]
            seen |= {key(c) for c in new}
            new = [search.fly(c, best) for c in sorted(new, key=lambda c: c.noise if c.noise is not None else math.inf)]
            cands += new
            winner = min((c for c in new if _better(c, best)), key=lambda c: c.objective, default=None)
            if winner is None:
                break
            best = winner
            if moves == REFINE_MOVES:
                search.complete = False
    return cands


def design_for_network(topology, analysis=None, *, budget: float | None = None) -> NetworkDesign:
    """Search the gains certified for the file's network with the least predicted e_p (module docstring).

    Parameters
    ----------
    topology : Topology
        Its ``verify:`` declares the network; ``design:`` gives the LMI settings and the budget.
    analysis : Analysis, optional
    budget : float, optional
        Seconds (default ``design.budget``).

    Raises
    ------
    ConfigError
        The file declares no network, or a negative budget.
    """
    from ..graph.spectra import analyze, check_assumptions

    s = topology.verify
    if s.ideal_network:
        raise ConfigError(f"{topology.source}: design.for_network: the file declares no network (verify.sensing, "
                          "verify.comms); declare the network to design for, or drop for_network")
    budget = topology.design.budget if budget is None else budget
    if budget < 0:
        raise ConfigError(f"{topology.source}: budget: must be >= 0 seconds, got {budget:g}")
    if analysis is None:
        analysis = analyze(topology)
        check_assumptions(analysis)
    if topology.n_followers > CACHE_FOLLOWERS:
        return _search(topology, analysis, budget)
    # The search depends on the topology as read (every setting, where it was read from: its messages
    # name it), the budget and this code: the same search of the same file is reused, not run again.
    key = {"topology": repr(topology), "budget": budget}
    found = cache.load(SEARCH_CACHE, key)
    if isinstance(found, NetworkDesign):
        return replace(found, analysis=analysis, reused=True)
    result = _search(topology, analysis, budget)
    cache.store(SEARCH_CACHE, key, replace(result, analysis=None))
    return result


def _search(topology, analysis, budget: float) -> NetworkDesign:
    """The search itself (module docstring)."""
    from ..certificate.network import certified_period, network_certificate, network_margins

    s = topology.verify
    start = time.perf_counter()
    period = certified_period(topology, s) * s.dt
    search = _Search(topology, analysis.graphs, CONTRACTION ** (period / s.duration), _limit(topology),
                     sigmas(topology), _quiet(topology), start, budget)
    cands = _refine(search, analysis, _grid(search, analysis))
    ok = [k for k, c in enumerate(cands) if c.status == "ok"]
    if not ok:
        return NetworkDesign(analysis, tuple(cands), None, None, search.rho_max, search.limit, search.complete,
                             time.perf_counter() - start, budget,
                             _binding(topology, cands, search.rho_max, period, search.limit))
    best = min(ok, key=lambda k: (cands[k].objective, k))
    cands[best] = chosen = replace(cands[best], status="chosen")
    net = network_certificate(topology, analysis.graphs, chosen.gains)
    net = replace(net, margins=network_margins(topology, analysis.graphs, chosen.gains))
    return NetworkDesign(analysis, tuple(cands), chosen, add_network(chosen.certificate, net), search.rho_max,
                         search.limit, search.complete, time.perf_counter() - start, budget)


def _binding(topology, cands, rho_max: float, period: float, limit) -> str:
    """One line: the constraint that no candidate meets, the furthest any got."""
    from ..certificate.network import describe

    s = topology.verify
    src, net = topology.source, describe(s.sensing, s.comms)
    rhos = [c.rho for c in cands if c.rho is not None]
    if any(c.status == "budget" for c in cands) and not any(c.e_p is not None for c in cands):
        return f"{src}: the search's budget ran out before any candidate was run; raise design.budget"
    if not any(c.status != "not certified" for c in cands):
        return f"{src}: no gains of the search pass the certificate from the numbers"
    if not rhos or min(rhos) >= 1:
        least = f"; the least ρ_net found is {min(rhos):.4g} per {period:g} s" if rhos else ""
        return (f"{src}: no gains of the search keep ρ_net < 1 on this network ({net}){least}; "
                "sample or broadcast faster, or shorten the latency and delay")
    if min(rhos) > rho_max:
        return (f"{src}: no gains contract the error 100-fold over verify.duration = {s.duration:g} s: that needs "
                f"ρ_net ≤ {rho_max:.4g} per {period:g} s, the least found is {min(rhos):.4g}; lengthen "
                "verify.duration or improve the network")
    unrun = sum(c.status == "budget" for c in cands)
    late = f" ({unrun} candidates not run: the budget ran out; raise design.budget)" if unrun else ""
    failed = [c for c in cands if c.status == "peak"]
    if limit is None or not failed:
        return f"{src}: no candidate of the search meets the constraints{late}"
    peaks = [(c.peak if c.peak is not None else c.sigmas * np.asarray(c.u_sd)) / limit for c in failed]
    worst = min(peaks, key=lambda r: r.max())
    k = int(np.argmax(worst))
    unit = " m/s²" if k < 3 else " rad/s²"
    return (f"{src}: no certified gains keep the peak input within the actuators' limit: the best reaches "
            f"{worst[k]:.3g}× the limit on {MOTION[k]} ({DOF[k]}: {worst[k] * limit[k]:.3g} of {limit[k]:.3g}{unit}); "
            f"relax verify.start or the disturbance, or choose stronger actuators{late}")
