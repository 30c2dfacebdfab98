"""Exceptions, one per way a run can go wrong, each with the CLI exit code of SPEC B3."""

from __future__ import annotations


class UuvsynthError(Exception):
    """Base class: every error uuvsynth raises on purpose.

    The message is one line meant for the user; ``exit_code`` is the code of SPEC B3. ``follow_up``
    is data, not words: a :class:`~uuvsynth.certificate.verdict.Hint` naming the analysis that shows
    more (the command line phrases it as its command); None when there is none.
    """

    exit_code = 2

    def __init__(self, message: str = "", *, follow_up=None):
        super().__init__(message)
        self.follow_up = follow_up


class ConfigError(UuvsynthError):
    """The topology or gains file is malformed, or a CLI option is out of range (exit 2)."""

    exit_code = 2


class TopologyError(UuvsynthError):
    """The graph violates an assumption of the paper (Assumption 2 or 3) (exit 2)."""

    exit_code = 2


class InfeasibleError(UuvsynthError):
    """The solver proved an LMI infeasible (exit 3)."""

    exit_code = 3


class SolverError(UuvsynthError):
    """The solver failed, or its inaccurate answer did not pass the independent check (exit 3)."""

    exit_code = 3


class SpectrumError(SolverError):
    """A sparse eigenvalue bound could not be verified to its stated gap (exit 3): a numerical
    failure of the spectra stage, never a verdict about the topology."""

    exit_code = 3


class SimulationError(UuvsynthError):
    """A closed-loop simulation broke down: pitch singularity or a non-finite state (exit 4)."""

    exit_code = 4


class IntegrationError(UuvsynthError):
    """The integrator, not the plant, cannot do the run: ``rk4`` asked at a step beyond its stability,
    or a stiff loop whose explicit integration exceeds the step budget (exit 2, a usage limit)."""

    exit_code = 2
