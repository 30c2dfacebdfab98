"""io — the ``verify:`` section: the closed-loop scenario and its impairments.

What a user asks ``uuvsynth verify`` to simulate, validated as strictly as the rest of the topology
file (SPEC B1): duration and step, the disturbance, the plant's uncertainty, where the followers
start, and the impairments of a real acoustic network and real actuators — sampled noisy sensing,
delayed lossy communication and actuator limits. Everything here only records what was asked; the
stages that simulate it are :mod:`uuvsynth.sim.actuators`, :mod:`uuvsynth.sim.impairments` and
:mod:`uuvsynth.sim.simulation`. Every impairment is off by default, so the paper's scenario is unchanged.
One dataclass per YAML mapping and its reader stand together, so that a key's type, default and
validation are read in one place.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

from ..errors import ConfigError
from .resources import check_steps
from .yamlio import Reader

MODELS = ("linear", "nonlinear", "both")
INTEGRATORS = ("auto", "rk4")
DISTURBANCE_KINDS = ("constant", "step", "sinusoid")
ACTUATOR_PRESETS = ("remus100", "bluerov2-heavy")  # derived in uuvsynth.sim.actuators (PRESETS)
DESO_INPUTS = ("applied", "commanded")
_TAU_ORDER = "[X, Y, Z, M, N]"
UNCERTAINTY_STREAM = 3  # spawn key of the uncertainty draw (0 initial state, 1 noise, 2 loss)


@dataclass(frozen=True)
class DisturbanceTerm:
    """One additive term of a custom disturbance profile, in output space (m/s², rad/s²).

    ``constant``: ``value`` for all t; ``step``: ``value`` from ``time`` on; ``sinusoid``:
    ``value · sin(frequency · t + phase)`` with ``frequency`` in rad/s.
    ``followers`` restricts the term to some followers (0-based indices); None means all.
    """

    kind: str
    value: tuple[float, ...]
    time: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0
    followers: tuple[int, ...] | None = None


@dataclass(frozen=True)
class Thresholds:
    """Pass/fail thresholds of ``verify`` (SPEC B4); ``saturation_fraction`` None means no limit,
    ``baseline_ratio`` 0 reports the comparison law without requiring the DESO to beat it."""

    e_p: float = 0.05
    e_v: float = 0.05
    e_d: float = 0.1
    baseline_ratio: float = 5.0
    saturation_fraction: float | None = None


@dataclass(frozen=True)
class LeaderSettings:
    """The leader (51)–(52): output ``p_0(t) = start + velocity · t`` ([x, y, z, θ, ψ]; m, rad, m/s,
    rad/s). The defaults are SPEC B4's scenario."""

    start: tuple[float, ...] = (5.0, 5.0, 5.0, 0.0, 0.0)
    velocity: tuple[float, ...] = (0.5, 0.3, 0.05, 0.0, 0.02)


@dataclass(frozen=True)
class StartSettings:
    """Initial follower outputs: positions uniform within ``±spread`` (m) of the leader's start in
    x, y, z, ``θ = 0``, ``ψ ~ U[−yaw, yaw]`` (rad) around the leader's heading. The defaults are
    SPEC B4's ``[0, 10]³`` around the default leader."""

    spread: float = 5.0
    yaw: float = 0.5


@dataclass(frozen=True)
class SensingSettings:
    """Relative-position sensing (``verify.sensing``): what the DESO's ζ_i (56) is built from.

    Attributes
    ----------
    rate : float or None
        Sampling rate (Hz); measurements are held between samples. None: continuous.
    noise : float
        1σ of the zero-mean Gaussian noise on x, y, z (m), independent per link and per sample.
    angle_noise : float
        1σ on θ, ψ (rad).
    latency : float
        Age of a measurement when it is used (s).
    """

    rate: float | None = None
    noise: float = 0.0
    angle_noise: float = 0.0
    latency: float = 0.0

    @property
    def ideal(self) -> bool:
        return self.rate is None and self.noise == 0 and self.angle_noise == 0 and self.latency == 0


@dataclass(frozen=True)
class CommsSettings:
    """Acoustic communication of the neighbours' estimates (``verify.comms``).

    Attributes
    ----------
    rate : float or None
        Broadcast rate (Hz); the receiver holds the last packet. None: continuous.
    delay : float
        Transit time of a packet (s).
    loss : float
        Probability that one packet on one link is lost, in [0, 1).
    extrapolate : bool
        Packets carry their send time and the receiver predicts them to the present: ``p̂_j + v̂_j · age``
        for a follower, ``p_0 + v_0 · age`` for the leader (``age = t − t_sent``; velocities as
        received). False: the paper's scenario, positions used as received.
    """

    rate: float | None = None
    delay: float = 0.0
    loss: float = 0.0
    extrapolate: bool = False

    @property
    def ideal(self) -> bool:
        return self.rate is None and self.delay == 0 and self.loss == 0


@dataclass(frozen=True)
class ActuatorSettings:
    """Actuator limits (``verify.actuators``), as asked; :mod:`uuvsynth.sim.actuators` resolves them.

    Attributes
    ----------
    preset : str or None
        ``remus100``: limits and time constants derived from the REMUS 100 actuator data;
        ``bluerov2-heavy``: from the BlueROV2 Heavy's eight-thruster allocation and T200 data.
    limits : tuple of 5 float or None
        ``|τ_k|`` bounds of the nonlinear model, ``[X, Y, Z, M, N]`` (N, N m).
    time_constant : tuple of 5 float or None
        First-order lag of each DOF (s).
    accel_limit : tuple of 5 float or None
        ``|u_k|`` bounds of the linear model (m/s², rad/s²).
    deso_input : {"applied", "commanded"}
        Which input the DESO (55) integrates: what the actuators delivered (default: no windup)
        or what the law asked for.
    """

    preset: str | None = None
    limits: tuple[float, ...] | None = None
    time_constant: tuple[float, ...] | None = None
    accel_limit: tuple[float, ...] | None = None
    deso_input: str = "applied"

    @property
    def ideal(self) -> bool:
        return self.preset is None and self.limits is None and self.time_constant is None and self.accel_limit is None


@dataclass(frozen=True)
class VerifySettings:
    """The ``verify:`` section (SPEC B1/B4)."""

    model: str = "both"
    duration: float = 30.0
    dt: float = 1.0e-3
    integrator: str = "auto"
    record_dt: float = 0.01
    seed: int = 0
    baseline: bool = True
    disturbance: str | tuple[DisturbanceTerm, ...] = "paper"
    uncertainty: float | tuple[float, float] = 1.0  # or [low, high]: drawn uniformly per realisation
    runs: int = 1  # seeded realisations (Monte-Carlo verify)
    min_pass_rate: float = 1.0  # share of the runs that must pass
    thresholds: Thresholds = field(default_factory=Thresholds)
    leader: LeaderSettings = field(default_factory=LeaderSettings)
    start: StartSettings = field(default_factory=StartSettings)
    sensing: SensingSettings = field(default_factory=SensingSettings)
    comms: CommsSettings = field(default_factory=CommsSettings)
    actuators: ActuatorSettings = field(default_factory=ActuatorSettings)

    @property
    def ideal_network(self) -> bool:
        """Continuous, exact sensing and instant comms: no network to certify or to simulate."""
        return self.sensing.ideal and self.comms.ideal

    @property
    def idealised(self) -> bool:
        """No impairment: an ideal network and unlimited actuators."""
        return self.ideal_network and self.actuators.ideal

    def realisation(self, seed: int) -> "VerifySettings":
        """The settings of the realisation ``seed``: that seed, and a plant uncertainty drawn
        uniformly from ``[low, high]`` on its own stream when a range is given."""
        u = self.uncertainty
        if isinstance(u, tuple):
            import numpy as np

            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(UNCERTAINTY_STREAM,)))
            u = float(rng.uniform(u[0], u[1]))
        return replace(self, seed=seed, uncertainty=u)


def _names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


# --------------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------------


def _disturbance(r: Reader, node: Any, followers: dict[str, int]) -> str | tuple[DisturbanceTerm, ...]:
    path = "verify.disturbance"
    if isinstance(node, str):
        return r.choice(node, path, ("paper", "none"))
    terms = []
    for k, item in enumerate(r.sequence(node, path, nonempty=True)):
        tpath = f"{path}[{k}]"
        t = r.mapping(item, tpath, ("type", "value", "time", "frequency", "phase", "followers"),
                      required=("type", "value"))
        term_kind = r.choice(t["type"], f"{tpath}.type", DISTURBANCE_KINDS)
        allowed = {"constant": set(), "step": {"time"}, "sinusoid": {"frequency", "phase"}}[term_kind]
        for key in ("time", "frequency", "phase"):
            if key in t and key not in allowed:
                raise r.fail(f"{tpath}.{key}", f"'{key}' does not apply to a {term_kind} term")
        sel = None
        if "followers" in t:
            refs = r.sequence(t["followers"], f"{tpath}.followers", nonempty=True)
            sel = tuple(r.follower(f, f"{tpath}.followers[{j}]", followers) for j, f in enumerate(refs))
        terms.append(DisturbanceTerm(
            kind=term_kind,
            value=r.vector(t["value"], f"{tpath}.value"),
            time=r.number(t.get("time", 0.0), f"{tpath}.time", minimum=0.0, strict=False),
            frequency=r.number(t.get("frequency", 0.0), f"{tpath}.frequency", minimum=0.0, strict=False),
            phase=r.number(t.get("phase", 0.0), f"{tpath}.phase"),
            followers=sel,
        ))
    return tuple(terms)


def _optional_rate(r: Reader, node: Any, path: str) -> float | None:
    return None if node is None else r.number(node, path, minimum=0.0)


def _leader(r: Reader, node: Any) -> LeaderSettings:
    s = r.mapping(node, "verify.leader", _names(LeaderSettings))
    base = LeaderSettings()
    return LeaderSettings(
        start=r.vector(s["start"], "verify.leader.start") if "start" in s else base.start,
        velocity=r.vector(s["velocity"], "verify.leader.velocity") if "velocity" in s else base.velocity,
    )


def _start(r: Reader, node: Any) -> StartSettings:
    s = r.mapping(node, "verify.start", _names(StartSettings))
    base = StartSettings()
    return StartSettings(
        spread=r.number(s.get("spread", base.spread), "verify.start.spread", minimum=0.0, strict=False),
        yaw=r.number(s.get("yaw", base.yaw), "verify.start.yaw", minimum=0.0, strict=False),
    )


def _sensing(r: Reader, node: Any) -> SensingSettings:
    p = "verify.sensing"
    s = r.mapping(node, p, _names(SensingSettings))
    out = SensingSettings(
        rate=_optional_rate(r, s.get("rate"), f"{p}.rate"),
        noise=r.number(s.get("noise", 0.0), f"{p}.noise", minimum=0.0, strict=False),
        angle_noise=r.number(s.get("angle_noise", 0.0), f"{p}.angle_noise", minimum=0.0, strict=False),
        latency=r.number(s.get("latency", 0.0), f"{p}.latency", minimum=0.0, strict=False),
    )
    if out.rate is None and (out.noise > 0 or out.angle_noise > 0):
        # White noise on a continuous measurement has no meaning independent of the step size.
        key = "noise" if out.noise > 0 else "angle_noise"
        raise r.fail(f"{p}.{key}", "noise is drawn once per sample: give a sampling rate (verify.sensing.rate, Hz)")
    return out


def _comms(r: Reader, node: Any) -> CommsSettings:
    p = "verify.comms"
    c = r.mapping(node, p, _names(CommsSettings))
    out = CommsSettings(
        rate=_optional_rate(r, c.get("rate"), f"{p}.rate"),
        delay=r.number(c.get("delay", 0.0), f"{p}.delay", minimum=0.0, strict=False),
        loss=r.number(c.get("loss", 0.0), f"{p}.loss", minimum=0.0, strict=False),
        extrapolate=r.boolean(c.get("extrapolate", False), f"{p}.extrapolate"),
    )
    if out.loss >= 1.0:
        raise r.fail(f"{p}.loss", f"must be in [0, 1) (a probability per packet), got {out.loss:g}")
    if out.rate is None and out.loss > 0:
        raise r.fail(f"{p}.loss", "loss is drawn once per packet: give a broadcast rate (verify.comms.rate, Hz)")
    return out


def _actuators(r: Reader, node: Any) -> ActuatorSettings:
    p = "verify.actuators"
    a = r.mapping(node, p, _names(ActuatorSettings))
    preset = a.get("preset")
    if preset is not None:
        preset = r.choice(preset, f"{p}.preset", ACTUATOR_PRESETS)
        for key in ("limits", "time_constant"):
            if key in a:
                raise r.fail(f"{p}.{key}", f"'{key}' comes from the preset '{preset}'; give either the preset or {key}")
    return ActuatorSettings(
        preset=preset,
        limits=None if a.get("limits") is None else r.vector(a["limits"], f"{p}.limits", minimum=0.0, what=_TAU_ORDER),
        time_constant=None if a.get("time_constant") is None else r.per_dof(a["time_constant"], f"{p}.time_constant",
                                                                             what=_TAU_ORDER),
        accel_limit=None if a.get("accel_limit") is None else r.per_dof(a["accel_limit"], f"{p}.accel_limit",
                                                                        what="[x, y, z, theta, psi]"),
        deso_input=r.choice(a.get("deso_input", "applied"), f"{p}.deso_input", DESO_INPUTS),
    )


def _thresholds(r: Reader, node: Any) -> Thresholds:
    th = r.mapping(node, "verify.thresholds", _names(Thresholds))
    values = {}
    for k, val in th.items():
        path = f"verify.thresholds.{k}"
        if k == "saturation_fraction":
            values[k] = None if val is None else r.number(val, path, minimum=0.0, strict=False, maximum=1.0)
        else:  # a baseline ratio of 0 reports the comparison without requiring it
            values[k] = r.number(val, path, minimum=0.0, strict=k != "baseline_ratio")
    return Thresholds(**values)


def _uncertainty(r: Reader, node: Any) -> float | tuple[float, float]:
    path = "verify.uncertainty"
    if isinstance(node, (list, tuple)):
        low, high = r.vector(node, path, length=2, minimum=0.0, what="[low, high] (factors of the nominal C, D, g)")
        if low > high:
            raise r.fail(path, f"range [{low:g}, {high:g}] has low > high")
        return (low, high)
    return r.number(node, path, minimum=0.0)


def parse_verify(r: Reader, node: Any, followers: dict[str, int]) -> VerifySettings:
    """Validate the ``verify:`` mapping (keys not given keep their defaults)."""
    v = r.mapping(node, "verify", _names(VerifySettings))
    base = VerifySettings()
    seed = r.integer(v.get("seed", base.seed), "verify.seed")
    return check_verify(r, VerifySettings(
        model=r.choice(v.get("model", base.model), "verify.model", MODELS),
        duration=r.number(v.get("duration", base.duration), "verify.duration", minimum=0.0),
        dt=r.number(v.get("dt", base.dt), "verify.dt", minimum=0.0),
        integrator=r.choice(v.get("integrator", base.integrator), "verify.integrator", INTEGRATORS),
        record_dt=r.number(v.get("record_dt", base.record_dt), "verify.record_dt", minimum=0.0),
        seed=seed,
        baseline=r.boolean(v.get("baseline", base.baseline), "verify.baseline"),
        disturbance=_disturbance(r, v.get("disturbance", base.disturbance), followers),
        uncertainty=_uncertainty(r, v.get("uncertainty", base.uncertainty)),
        runs=r.integer(v.get("runs", base.runs), "verify.runs", minimum=1),
        min_pass_rate=r.number(v.get("min_pass_rate", base.min_pass_rate), "verify.min_pass_rate", minimum=0.0,
                               strict=False, maximum=1.0),
        thresholds=_thresholds(r, v.get("thresholds", {})),
        leader=_leader(r, v.get("leader", {})),
        start=_start(r, v.get("start", {})),
        sensing=_sensing(r, v.get("sensing", {})),
        comms=_comms(r, v.get("comms", {})),
        actuators=_actuators(r, v.get("actuators", {})),
    ))


def check_verify(r: Reader, v: VerifySettings) -> VerifySettings:
    """Checks across fields (also run on the merge of the file and the command line)."""
    if v.dt > v.duration:
        raise r.fail("verify.dt", f"time step {v.dt:g} s is longer than the duration {v.duration:g} s")
    check_steps(f"{r.source}: verify.duration", v.duration, v.dt)
    for section, rate in (("sensing", v.sensing.rate), ("comms", v.comms.rate)):
        if rate is not None and rate * v.dt > 1.0:
            raise r.fail(f"verify.{section}.rate", f"{rate:g} Hz is faster than the time step {v.dt:g} s allows "
                         f"(at most {1 / v.dt:g} Hz)")
    return v


# --------------------------------------------------------------------------------------------------
# Command-line overrides
# --------------------------------------------------------------------------------------------------

# Keyword of override_verify → (section, field) of verify:; a None section is a top-level field.
_OPTIONS = {
    "model": (None, "model"), "duration": (None, "duration"), "dt": (None, "dt"), "seed": (None, "seed"),
    "integrator": (None, "integrator"), "record_dt": (None, "record_dt"),
    "baseline": (None, "baseline"), "uncertainty": (None, "uncertainty"), "runs": (None, "runs"),
    "sensing_rate": ("sensing", "rate"), "noise": ("sensing", "noise"),
    "delay": ("comms", "delay"), "loss": ("comms", "loss"),
}


# Keyword of override_verify → the YAML path an error about it names.
OPTION_PATHS = {key: "verify." + ".".join(p for p in path if p) for key, path in _OPTIONS.items()} | {
    "actuators": "verify.actuators"}


def override_verify(settings: VerifySettings, source: str = "command line", *, actuators: str | None = None,
                    **values: Any) -> VerifySettings:
    """Replace fields of a :class:`VerifySettings` (from command-line options), validated like the file.

    ``values`` are ``model``, ``duration``, ``dt``, ``integrator``, ``record_dt``, ``seed``,
    ``baseline``, ``uncertainty``, ``runs``, ``sensing_rate``, ``noise``, ``delay``, ``loss``;
    ``actuators`` is a preset (``remus100``, ``bluerov2-heavy``) or ``none`` (no limits). ``None``
    values are ignored, so options that were not given keep the file's values. Errors name the
    setting's YAML path (``OPTION_PATHS``: ``command line: verify.sensing.noise: must be >= 0``).
    """
    given = {k: v for k, v in values.items() if v is not None}
    unknown = set(given) - set(_OPTIONS)
    if unknown:
        raise TypeError(f"override_verify: unknown option(s) {', '.join(sorted(unknown))}")
    doc: dict[str, Any] = {}
    for key, value in given.items():
        section, name = _OPTIONS[key]
        (doc.setdefault(section, {}) if section else doc)[name] = value
    if actuators is not None:
        if actuators not in ("none",) + ACTUATOR_PRESETS:
            raise ConfigError(f"{source}: verify.actuators: must be one of none, {', '.join(ACTUATOR_PRESETS)}, "
                              f"got {actuators!r}")
        doc["actuators"] = {} if actuators == "none" else {"preset": actuators}
    r = Reader(source)
    parsed = parse_verify(r, _merge_sections(settings, doc), {})
    merged = replace(settings, **{k: getattr(parsed, k) for k in doc})
    return check_verify(r, merged)


def _merge_sections(settings: VerifySettings, doc: dict) -> dict:
    """The options as a verify: mapping, each impairment section completed with the file's values
    (so that ``--noise`` is checked against the file's sampling rate)."""
    out = dict(doc)
    for section in ("sensing", "comms"):
        if section in doc:
            current = {f.name: getattr(getattr(settings, section), f.name) for f in fields(getattr(settings, section))}
            out[section] = {**current, **doc[section]}
    return out
