"""io — topology file (SPEC B1) to typed, frozen dataclasses.

Loading is strict: unknown keys are rejected with a "did you mean" hint and every rejection is a
:class:`~uuvsynth.errors.ConfigError` whose one-line message names the file, the YAML path and what to
do, e.g. ``topology.yaml: modes.G2.edges[1]: unknown follower 'F7' (followers are F1, F2, F3, F4)``.

This stage checks the file's form only. The paper's graph assumptions (every follower reachable from
the leader) belong to the graph stages and are checked by :func:`uuvsynth.graph.spectra.check_assumptions`.

The graph sections (followers, modes, schedule) are read by :mod:`uuvsynth.io.modes`; their types
``Mode`` and ``Schedule`` are importable from here.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

from .modes import Mode, Schedule, parse_followers, parse_graph, parse_schedule
from .resources import check_design
from .scenario import VerifySettings, parse_verify
from .yamlio import N_DOF, Reader, kind, read_yaml

SCHEMA = "uuvsynth/topology/1"

OBJECTIVES = ("min-gain", "feasibility")
FORMULATIONS = ("channel", "full")
SOLVERS = ("CLARABEL", "SCS")


@dataclass(frozen=True)
class DesignSettings:
    """The ``design:`` section: decay rates, γ, objective and solver settings (SPEC A6)."""

    observer_decay: float = 2.0
    controller_decay: float = 0.5
    gamma: float = 1.0
    paper_strict: bool = False
    objective: str = "min-gain"
    formulation: str = "channel"
    solver: str = "CLARABEL"
    tolerance: float = 1.0e-9
    for_network: bool = False  # search gains certified for verify's network (uuvsynth.study.netdesign)
    for_any_order: bool = False  # search gains certified for every admissible order (uuvsynth.study.orderdesign)
    budget: float = 60.0  # s the for_network or for_any_order search may take

    @property
    def alpha_o(self) -> float:
        """Observer decay rate α_o actually used (1/s); 0 when ``paper_strict``."""
        return 0.0 if self.paper_strict else self.observer_decay

    @property
    def alpha_c(self) -> float:
        """Controller decay rate α_c actually used (1/s); 0 when ``paper_strict``."""
        return 0.0 if self.paper_strict else self.controller_decay

    @property
    def margin(self) -> float:
        """Strictness margin ε of the LMIs: ten times the solver tolerance (SPEC A6)."""
        return 10.0 * self.tolerance


@dataclass(frozen=True)
class Topology:
    """A parsed topology file.

    Attributes
    ----------
    name : str
        ``name:`` from the file, or the file's stem.
    followers : tuple of str
        Follower names; index ``i`` here is follower ``i + 1`` of the paper.
    modes : tuple of Mode
        One mode (fixed topology) or several (switching set).
    schedule : Schedule or None
        Switching signal; None for a fixed topology.
    formation : tuple of tuple of float, shape (N, 5)
        Offsets r_i in ``[x, y, z, θ, ψ]`` (m, rad); zeros give the paper's consensus.
    design, verify : DesignSettings, VerifySettings
    source : str
        File name used in messages.
    sha256 : str
        Hash of the file's bytes (or of the canonical YAML of a mapping parsed directly).
    generator : dict or None
        How the graph was generated (``generate:``) or read (``edges_file:``), for the gains file.
    """

    name: str
    followers: tuple[str, ...]
    modes: tuple[Mode, ...]
    schedule: Schedule | None
    formation: tuple[tuple[float, ...], ...]
    design: DesignSettings
    verify: VerifySettings
    source: str
    sha256: str
    generator: dict | None = None

    @property
    def n_followers(self) -> int:
        return len(self.followers)

    @property
    def switching(self) -> bool:
        """True for a switching set (more than one mode)."""
        return len(self.modes) > 1


def _design(r: Reader, node: Any) -> DesignSettings:
    d = r.mapping(node, "design", tuple(DesignSettings.__dataclass_fields__))
    base = DesignSettings()
    tol = r.number(d.get("tolerance", base.tolerance), "design.tolerance", minimum=0.0)
    if tol > 1e-3:
        raise r.fail("design.tolerance", f"must be at most 1e-3 for a meaningful certificate, got {tol:g}")
    return DesignSettings(
        observer_decay=r.number(d.get("observer_decay", base.observer_decay), "design.observer_decay",
                                minimum=0.0, strict=False),
        controller_decay=r.number(d.get("controller_decay", base.controller_decay), "design.controller_decay",
                                  minimum=0.0, strict=False),
        gamma=r.number(d.get("gamma", base.gamma), "design.gamma", minimum=0.0),
        paper_strict=r.boolean(d.get("paper_strict", base.paper_strict), "design.paper_strict"),
        objective=r.choice(d.get("objective", base.objective), "design.objective", OBJECTIVES),
        formulation=r.choice(d.get("formulation", base.formulation), "design.formulation", FORMULATIONS),
        solver=r.choice(d.get("solver", base.solver), "design.solver", SOLVERS, upper=True),
        tolerance=tol,
        for_network=r.boolean(d.get("for_network", base.for_network), "design.for_network"),
        for_any_order=r.boolean(d.get("for_any_order", base.for_any_order), "design.for_any_order"),
        budget=r.number(d.get("budget", base.budget), "design.budget", minimum=0.0, strict=False),
    )


_TOP_KEYS = ("schema", "name", "followers", "edges", "edges_file", "generate", "leader", "modes", "schedule",
             "formation", "design", "verify")


def parse_topology(doc: Any, source: str = "<topology>", sha256: str | None = None) -> Topology:
    """Validate a loaded YAML document (SPEC B1) and build a :class:`Topology`.

    Parameters
    ----------
    doc : Any
        The document, normally a mapping from ``yaml.safe_load``.
    source : str
        Name used in error messages (the file name).
    sha256 : str, optional
        Hash of the file's bytes; computed from the canonical YAML of ``doc`` when omitted.

    Raises
    ------
    ConfigError
        Any violation of the schema, with the YAML path.
    """
    r = Reader(source)
    top = r.mapping(doc, "", _TOP_KEYS, required=("followers",), what=" (a topology file starts with 'followers:')")
    if "schema" in top and top["schema"] != SCHEMA:
        raise r.fail("schema", f"unsupported schema {top['schema']!r}; this version reads {SCHEMA!r}")
    followers = parse_followers(r, top["followers"])
    index = {name: k for k, name in enumerate(followers)}

    verify = parse_verify(r, top.get("verify", {}), index)
    modes, generated_schedule, generator = parse_graph(r, top, followers, index, verify)
    check_design(f"{source}: followers", len(followers), [len(m.edges) for m in modes])
    schedule = None
    if len(modes) > 1:
        if "schedule" not in top and generated_schedule is None:
            raise r.fail("schedule", f"a switching set of {len(modes)} modes needs a schedule (sequence, dwell)")
        schedule = parse_schedule(r, top.get("schedule", generated_schedule), modes)
    elif "schedule" in top:
        raise r.fail("schedule", "a schedule needs at least two modes; remove it for a fixed topology")

    formation = [[0.0] * N_DOF for _ in followers]
    offsets = top.get("formation", {})
    if not isinstance(offsets, dict):
        raise r.fail("formation", f"expected a mapping of follower to [x, y, z, theta, psi], got {kind(offsets)}")
    for key, vec in offsets.items():
        i = r.follower(key, f"formation.{key}", index)
        formation[i] = list(r.vector(vec, f"formation.{key}"))

    name = top.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise r.fail("name", f"expected a non-empty string, got {kind(name)}")
    if sha256 is None:
        sha256 = hashlib.sha256(yaml.safe_dump(doc, sort_keys=True).encode()).hexdigest()
    return Topology(
        name=name,
        followers=followers,
        modes=modes,
        schedule=schedule,
        formation=tuple(tuple(row) for row in formation),
        design=_design(r, top.get("design", {})),
        verify=verify,
        source=source,
        sha256=sha256,
        generator=generator,
    )


def load_topology(path: str | Path) -> Topology:
    """Read and validate a topology file (SPEC B1).

    The graph assumptions are not checked here; see :func:`uuvsynth.graph.spectra.check_assumptions`
    (or use :func:`uuvsynth.load`, which does both).
    """
    doc, raw = read_yaml(path)
    return parse_topology(doc, source=str(path), sha256=hashlib.sha256(raw).hexdigest())


DESIGN_PATHS = {f.name: f"design.{f.name}" for f in fields(DesignSettings)}  # keyword → the YAML path errors name


def override_design(settings: DesignSettings, source: str = "command line", **values: Any) -> DesignSettings:
    """Replace fields of a :class:`DesignSettings`, validated like the file's ``design:`` section.

    ``None`` values are ignored, so CLI options that were not given leave the file's values.
    """
    given = {k: v for k, v in values.items() if v is not None}
    parsed = _design(Reader(source), given)  # errors name the setting's YAML path, design.<keyword>
    return replace(settings, **{k: getattr(parsed, k) for k in given})
