"""certificate — the verdict: one type for a design's certificate and for deployed gains' (SPEC A7).

A certificate is a list of :class:`Check` s, each a value against a limit, and what they add up to:
certified when every check passes, with one reason per failed check. The certificate from the
numbers (:mod:`uuvsynth.certificate.recertify`) fills it for any gains; a design's certificate
(:mod:`uuvsynth.certificate.checks`) adds the LMI residuals and, when not certified, its hints; the
network certificate (:mod:`uuvsynth.certificate.network`) joins it with :func:`add_network`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .anyorder import AnyOrder
    from .network import NetworkCertificate
    from .periodic import Monodromy


class CheckKind(str, Enum):
    """What a check tests. Code matches the kind, never the check's name (which documents show)."""

    POSITIVE_DEFINITE = "positive definite"  # P ≻ 0, X ≻ 0 (A7.1)
    LMI_RESIDUAL = "LMI residual"  # the balanced LMI matrix rebuilt in NumPy (A7.1)
    LIFT = "lift"  # the full formulation's gains equal L_s ⊗ I_5, K_s ⊗ I_5
    OBSERVER_DECAY = "observer decay"  # per mode (A7.2)
    CONTROLLER_DECAY = "controller decay"
    ASSUMPTION = "assumption"  # Assumption 2 or 3 (A7.3)
    MONODROMY = "monodromy"  # a cyclic schedule's exact test (A7.4)
    ALL_ORDERS_BOUND = "all-orders bound"  # a random-order schedule's sufficient bound (A7.5)
    ANY_ORDER = "any-order rate"  # every admissible order: the worst growth rate's interval (A7.6)

    @property
    def decay(self) -> bool:
        return self in (CheckKind.OBSERVER_DECAY, CheckKind.CONTROLLER_DECAY)


@dataclass(frozen=True)
class Check:
    """One certificate check: ``value`` compared against ``limit`` (NaN when it could not be computed;
    ``detail`` then says why, and no document shows the NaN)."""

    kind: CheckKind
    name: str
    value: float
    limit: float
    passed: bool
    detail: str = ""

    @property
    def computed(self) -> bool:
        return not math.isnan(self.value)


@dataclass(frozen=True)
class Hint:
    """What binds, or what to try, when a design is not certified.

    ``follow_up`` is what to run next, as data: ``"suggest"`` (the links or pins that raise λ0 most
    in the topology file ``args[0]``), ``"dwell-map"`` (its stable common dwell times),
    ``"redesign"`` (design for it again, or re-certify the gains file ``args[1]`` against it) or
    ``"recertify"`` (re-certify gains against a changed topology); the report phrases it as the
    command that runs it (:func:`uuvsynth.report.certification.hint_text`).
    """

    text: str
    follow_up: str | None = None
    args: tuple[str, ...] = ()


def failed(checks) -> tuple[str, ...]:
    """One line per failed check: its value against its limit, or why it was not computed (an any-order
    rate: its interval and the signal that attains the lower end, which a value cannot say)."""
    return tuple(f"{c.name}: {c.detail}" if not c.computed or c.kind is CheckKind.ANY_ORDER else
                 f"{c.name}: {c.value:.6g} does not meet the limit {c.limit:.6g}" for c in checks if not c.passed)


@dataclass(frozen=True)
class Certificate:
    """Verdict on gains for one topology, with what was achieved beside what was asked.

    Attributes
    ----------
    file : str
        The topology's source.
    certified : bool
    reasons : tuple of str
        One line per failed check (and the network's, when it fails).
    checks : tuple of Check
    notes : tuple of str
        What the user should know though nothing failed: zero eigenvalues (components the leader
        does not reach in a mode), sufficient-only tests, inaccurate solves accepted.
    monodromy : Monodromy or None
        For cyclic schedules.
    lambda0 : float
        Smallest positive structure eigenvalue over the modes (NaN when there is none).
    lambda0_mode : str
    decay_obs, decay_ctl : float or None
        Achieved decay rates (1/s): the least over every mode's positive eigenvalues.
    binding : tuple of (str, float) or None
        Mode and eigenvalue at which the observer decay is least.
    alpha_o, alpha_c : float
        Required decay rates (1/s).
    unreachable : tuple of str
        Followers the leader does not reach (Assumption 2 or 3 fails when there are any).
    hints : tuple of Hint
        When a design is not certified: what binds and what to try.
    any_order : AnyOrder or None
        ``order: any``: the worst growth rate of each error system over every admissible signal.
    network : NetworkCertificate or None
        For the network the topology's ``verify:`` declares, when it was certified; its verdict is
        part of ``certified``.
    """

    file: str
    certified: bool
    reasons: tuple[str, ...]
    checks: tuple[Check, ...]
    notes: tuple[str, ...]
    monodromy: Monodromy | None
    lambda0: float
    lambda0_mode: str
    decay_obs: float | None
    decay_ctl: float | None
    binding: tuple[str, float] | None
    alpha_o: float
    alpha_c: float
    unreachable: tuple[str, ...] = ()
    hints: tuple[Hint, ...] = ()
    network: NetworkCertificate | None = None
    any_order: AnyOrder | None = None

    @property
    def exit_code(self) -> int:
        """0 certified, 1 not certified (SPEC B3)."""
        return 0 if self.certified else 1

    def with_checks(self, first: list[Check], notes: list[str]) -> Certificate:
        """This certificate with ``first`` checked before its own checks (and their notes before its own)."""
        checks = tuple(first) + self.checks
        reasons = failed(checks)
        return replace(self, checks=checks, reasons=reasons, certified=not reasons, notes=tuple(notes) + self.notes)


def add_network(cert: Certificate, net: NetworkCertificate | None) -> Certificate:
    """The certificate with the network certificate's verdict and reason joined to its own; unchanged
    when there is no network."""
    if net is None:
        return cert
    return replace(cert, certified=cert.certified and net.certified, network=net,
                   reasons=cert.reasons + ((net.reason,) if net.reason else ()))
