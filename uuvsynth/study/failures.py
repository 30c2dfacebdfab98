"""study — the losses what-if studies: single and double failures, the degraded topology, ranked results.

Shared by both readings, :func:`uuvsynth.study.whatif.what_if` (given gains) and
:func:`uuvsynth.study.redesign.what_if_redesign` (a design per degraded topology).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..certificate.periodic import Monodromy
from ..certificate.recertify import Deployed, certify_gains
from ..certificate.verdict import Certificate, Hint
from ..errors import ConfigError
from ..io.config import Mode, Topology

if TYPE_CHECKING:
    from ..lmi.synthesis import Synthesis

PAIRS_LIMIT = 2000  # --pairs: every pair up to this many, a seeded sample of this many beyond
PAIRS_SEED = 0
WHATIF_FLEET_LIMIT = 2000  # followers: what-if re-certifies once per link, pin and vehicle — quadratic beyond


@dataclass(frozen=True)
class Failure:
    """One loss: ``kind`` is ``link`` (``nodes`` = its two ends), ``pin`` or ``vehicle``; ``mode`` is
    the mode it happens in (None for a vehicle: it leaves every mode)."""

    kind: str
    nodes: tuple[str, ...]
    mode: str | None = None

    @property
    def label(self) -> str:
        where = f" in {self.mode}" if self.mode is not None and self.mode != "fixed" else ""
        if self.kind == "link":
            return f"link {self.nodes[0]}–{self.nodes[1]}{where}"
        return f"{self.kind} {self.nodes[0]}{where}"


@dataclass(frozen=True)
class FailureResult:
    """A failure (or pair) and its re-certification.

    Attributes
    ----------
    failures : tuple of Failure
    lambda0 : float
        Smallest positive structure eigenvalue after the loss.
    unreachable : tuple of str
        Followers the leader no longer reaches (the assumption fails when any).
    certified : bool
    decay_obs, decay_ctl : float or None
        Achieved decay rates (1/s); a lower bound over ``[λ_min, λ_max]`` on the fast route.
    monodromy : Monodromy or None
    reasons : tuple of str
    margin : float
        The least margin (1/s) that ranks the failure; −inf when no gains were designed for it.
    synthesis : Synthesis or None
        With :func:`what_if_redesign`: the design for the degraded topology (None when the
        assumption fails or the LMIs are infeasible); None for given gains.
    """

    failures: tuple[Failure, ...]
    lambda0: float
    unreachable: tuple[str, ...]
    certified: bool
    decay_obs: float | None
    decay_ctl: float | None
    monodromy: Monodromy | None
    reasons: tuple[str, ...]
    margin: float
    synthesis: Synthesis | None = None

    @property
    def label(self) -> str:
        return " + ".join(f.label for f in self.failures)

    @property
    def severity(self) -> tuple:
        """Sort key, most severe first."""
        return (0 if self.unreachable else 1 if not self.certified else 2, self.margin, self.label)


class FailureVerdict:
    """N-1 verdict over the single failures: 0 when every one is certified, else 1."""

    singles: tuple[FailureResult, ...]

    @property
    def broken(self) -> tuple[FailureResult, ...]:
        return tuple(r for r in self.singles if not r.certified)

    @property
    def secure(self) -> bool:
        return not self.broken

    @property
    def exit_code(self) -> int:
        return 0 if self.secure else 1


def failures_of(top: Topology) -> list[Failure]:
    """Every single link loss (each edge of each mode), pin loss and vehicle loss."""
    names = top.followers
    out = [Failure("link", (names[i], names[j]), m.name) for m in top.modes for i, j, _ in m.edges]
    out += [Failure("pin", (names[i],), m.name) for m in top.modes for i, _ in m.pins]
    if top.n_followers > 1:
        out += [Failure("vehicle", (name,)) for name in names]
    return out


def without(top: Topology, failures) -> Topology:
    """The topology after the given losses (vehicles leave with their links from every mode)."""
    gone = {f.nodes[0] for f in failures if f.kind == "vehicle"}
    keep = [i for i, name in enumerate(top.followers) if name not in gone]
    index = {old: new for new, old in enumerate(keep)}
    lost_links = {(f.mode, frozenset(f.nodes)) for f in failures if f.kind == "link"}
    lost_pins = {(f.mode, f.nodes[0]) for f in failures if f.kind == "pin"}
    names = top.followers
    modes = []
    for m in top.modes:
        edges = tuple((index[i], index[j], w) for i, j, w in m.edges
                      if i in index and j in index and (m.name, frozenset((names[i], names[j]))) not in lost_links)
        pins = tuple((index[i], w) for i, w in m.pins if i in index and (m.name, names[i]) not in lost_pins)
        modes.append(Mode(m.name, edges, pins))
    label = " + ".join(f.label for f in failures)
    return replace(top, followers=tuple(names[i] for i in keep), modes=tuple(modes),
                   formation=tuple(top.formation[i] for i in keep), source=f"{top.source} without {label}")


def _margin(cert: Certificate) -> float:
    parts = [np.inf]
    if cert.decay_obs is not None:
        parts += [cert.decay_obs - cert.alpha_o, cert.decay_ctl - cert.alpha_c]
    if cert.monodromy is not None:  # an unresolved radius leaves no margin
        parts += [-np.inf if r is None else -r for r in (cert.monodromy.rate_obs, cert.monodromy.rate_ctl)]
    return float(min(parts))


def from_certificate(failures, cert: Certificate) -> FailureResult:
    return FailureResult(tuple(failures), cert.lambda0, cert.unreachable, cert.certified and not cert.unreachable,
                         cert.decay_obs, cert.decay_ctl, cert.monodromy, cert.reasons, _margin(cert))


def recertified_failures(top: Topology, deployed: Deployed, cases) -> list[FailureResult]:
    certs = certify_gains(deployed, [without(top, case) for case in cases])
    return [from_certificate(case, cert) for case, cert in zip(cases, certs)]


def check_size(topology: Topology) -> None:
    if topology.n_followers > WHATIF_FLEET_LIMIT:
        raise ConfigError(f"{topology.source}: followers: what-if handles fleets of up to {WHATIF_FLEET_LIMIT:,} "
                          "followers "
                          f"(one re-certification per link, pin and vehicle), this one has {topology.n_followers:,}",
                          follow_up=Hint("", "recertify"))


def ranked(results) -> tuple[FailureResult, ...]:
    return tuple(sorted(results, key=lambda r: r.severity))


def pair_cases(topology: Topology, singles: list[Failure]) -> tuple[list[tuple[Failure, Failure]], int]:
    """Every pair of single failures up to ``PAIRS_LIMIT``, a seeded sample beyond; and how many there are."""
    combos = list(itertools.combinations(range(len(singles)), 2))
    total = len(combos)
    if total > PAIRS_LIMIT:
        pick = np.random.default_rng(PAIRS_SEED).choice(total, PAIRS_LIMIT, replace=False)
        combos = [combos[k] for k in np.sort(pick)]
    cases = [(singles[a], singles[b]) for a, b in combos]
    return [c for c in cases if not (c[0].kind == c[1].kind == "vehicle" and topology.n_followers == 2)], total
