"""study — the ``design`` pipeline: analysis → LMIs → certificate, or the network-aware search (SPEC B3).

What ``uuvsynth design`` does without files. With ``design.for_network`` the gains come from the
search of :mod:`uuvsynth.study.netdesign`, which flies candidates on the linear model, so this pipeline
sits above the simulation stage; the certificate it returns is the certificate stage's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..certificate.checks import binding, certify
from ..certificate.network import network_certificate
from ..certificate.recertify import Deployed
from ..certificate.verdict import Certificate, add_network
from ..errors import ConfigError, InfeasibleError, SolverError
from ..graph.spectra import Analysis, analyze, check_assumptions
from ..io.config import DesignSettings, Topology
from ..lmi.channel import Gains
from ..lmi.synthesis import Synthesis, synthesize


@dataclass(frozen=True)
class Design:
    """A topology's analysis, the synthesised gains and their certificate."""

    analysis: Analysis
    synthesis: Synthesis
    certificate: Certificate

    @property
    def gains(self) -> Gains:
        return self.synthesis.gains

    def deployed(self, source: str = "design") -> Deployed:
        """The gains with the decay rates they are certified for (what ``certify --gains`` re-checks)."""
        s = self.synthesis.settings
        return Deployed(self.gains, s.alpha_o, s.alpha_c, source)

    @property
    def exit_code(self) -> int:
        """0 certified, 1 not certified (SPEC B3)."""
        return 0 if self.certificate.certified else 1


def design(topology: Topology, settings: DesignSettings | None = None) -> Design:
    """Analyse, synthesise and certify: the whole of ``uuvsynth design`` without files.

    With ``design.for_network`` the gains come from the network search
    (:func:`uuvsynth.study.netdesign.design_for_network`), and a :class:`uuvsynth.study.netdesign.NetworkDesign`
    is returned (``.gains``, ``.certificate``, ``.analysis`` as here).

    Parameters
    ----------
    topology : Topology
    settings : DesignSettings, optional
        Overrides the topology's ``design:`` section.

    Raises
    ------
    ConfigError
        ``for_network`` and ``for_any_order`` both set.
    TopologyError
        Assumption 2 or 3 fails (nothing to design for).
    InfeasibleError, SolverError
    NotCertifiedError
        ``for_network`` or ``for_any_order`` and no candidate is certified (exit 1; the message names the
        binding constraint).
    """
    if settings is not None:
        topology = replace(topology, design=settings)
    if topology.design.for_network and topology.design.for_any_order:
        # the two searches certify different sets of signals; their union has no search yet
        raise ConfigError(f"{topology.source}: design.for_any_order: set one of for_network and for_any_order; "
                          "with order: any and a network, for_any_order also bounds every order on the network")
    analysis = analyze(topology)
    check_assumptions(analysis)
    if topology.design.for_network:
        return _for_network(topology, analysis)
    if topology.design.for_any_order:
        from .orderdesign import for_any_order

        return for_any_order(topology, analysis)
    try:
        syn = synthesize(analysis.lambda0, topology.design, switching=topology.switching)
        cert = certify(analysis, syn)
    except (InfeasibleError, SolverError) as exc:
        msg = str(exc) if str(exc).startswith(topology.source) else f"{topology.source}: {exc}"
        hint = binding(analysis)
        raise type(exc)(f"{msg}; {hint.text}", follow_up=hint) from None
    return Design(analysis, syn, add_network(cert, network_certificate(topology, analysis.graphs, syn.gains)))



def _for_network(topology: Topology, analysis: Analysis):
    from .netdesign import NotCertifiedError, design_for_network

    d = design_for_network(topology, analysis)
    if d.chosen is None:
        raise NotCertifiedError(d.reason)
    return d
