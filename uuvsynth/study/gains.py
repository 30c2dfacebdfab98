"""study — the gains a command studies: a gains file read back (SPEC B4), or gains designed now.

Every command that needs gains obtains them here, one way (:func:`obtain_gains`): ``--gains FILE``
reads the numbers (the file's own ``certified`` flag is compared with the verdict recomputed from
them, never trusted), and without a file the topology's ``design:`` section is designed now — the
LMIs, or the network-aware search with ``design.for_network``. :func:`recertify_files` is
``certify --gains``: one gains file against many topology files, batched. Writing gains files is
the report stage's (:mod:`uuvsynth.report.gainsfile`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..certificate.recertify import Deployed, certify_analysis, certify_gains, with_network
from ..certificate.verdict import Certificate, Hint
from ..errors import ConfigError, UuvsynthError
from ..graph.topology import assumption_message
from ..io.config import Topology, load_topology
from ..io.yamlio import read_yaml
from ..lmi.channel import Gains

if TYPE_CHECKING:
    from ..certificate.anyorder import AnyOrder
    from ..certificate.network import NetworkCertificate
    from ..graph.spectra import Analysis
    from ..io.scenario import VerifySettings
    from .design import Design
    from .netdesign import NetworkDesign

GAINS_SCHEMA = "uuvsynth/gains/1"


@dataclass(frozen=True)
class GainsFile:
    """A gains file read back: the gains with the decay rates they were designed for, and the hash
    of the topology file they were designed for."""

    deployed: Deployed
    sha256: str | None


def _numbers(src: str, keys: tuple[str, ...], node: Any, size: int) -> np.ndarray:
    if not (isinstance(node, list) and len(node) == size
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in node)):
        raise ConfigError(f"{src}: {'.'.join(keys)}: expected {size} numbers, got {node!r}")
    a = np.asarray(node, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{src}: {'.'.join(keys)}: expected finite numbers, got {node!r}")
    return a


def read_gains(path: str | Path) -> GainsFile:
    """Read a gains file (YAML or JSON), for any topology.

    Raises
    ------
    ConfigError
        Unreadable, or not a gains file (one line naming the key).
    """
    doc, _ = read_yaml(path)  # YAML is a superset of JSON
    src = str(path)

    def get(*keys: str) -> Any:
        node = doc
        for k in keys:
            if not isinstance(node, dict) or k not in node:
                raise ConfigError(f"{src}: {'.'.join(keys)}: missing; write the file with `uuvsynth design`")
            node = node[k]
        return node

    if get("schema") != GAINS_SCHEMA:
        raise ConfigError(f"{src}: schema: expected {GAINS_SCHEMA!r}; write the file with `uuvsynth design`")
    arrays = [_numbers(src, keys, get(*keys), size)
              for keys, size in ((("observer", "L_s"), 3), (("controller", "K_s"), 2), (("baseline", "K_s"), 2))]
    decays = []
    for key in ("alpha_o", "alpha_c"):
        value = get("design", key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise ConfigError(f"{src}: design.{key}: expected a decay rate >= 0, got {value!r}")
        decays.append(float(value))
    recorded = doc.get("certificate", {}).get("certified") if isinstance(doc.get("certificate"), dict) else None
    sha = doc.get("topology", {}).get("sha256") if isinstance(doc.get("topology"), dict) else None
    recorded = recorded if isinstance(recorded, bool) else None
    return GainsFile(Deployed(Gains(*arrays), decays[0], decays[1], src, recorded), sha)


def load_gains(path: str | Path, topology: Topology) -> Deployed:
    """Read a gains file and check it was designed for ``topology`` (same file hash), as ``verify
    --gains`` requires (SPEC B4).

    Raises
    ------
    ConfigError
        Unreadable, not a gains file, or designed for another topology file.
    """
    g = read_gains(path)
    if g.sha256 != topology.sha256:
        raise ConfigError(f"{path}: topology.sha256: the gains were designed for another version of the topology "
                          f"than {topology.source}", follow_up=Hint("", "redesign", (topology.source, str(path))))
    return g.deployed


def recorded_mismatch(deployed: Deployed, certified: bool) -> str | None:
    """One line when the file's own verdict differs from the one recomputed from its numbers."""
    if deployed.recorded is None or deployed.recorded == certified:
        return None
    said, found = ("certified", "NOT certified") if deployed.recorded else ("not certified", "certified")
    return (f"{deployed.source}: certificate.certified says {said}, but its gains are {found} when the "
            "certificate is recomputed from the numbers; the recomputed verdict is used")


@dataclass(frozen=True)
class ObtainedGains:
    """Gains to study and where they come from.

    Attributes
    ----------
    deployed : Deployed
        The gains with the decay rates they must achieve.
    design : Design or NetworkDesign or None
        The design, when the gains were designed now (its certificate included); None when read.
    path : str or None
        The gains file, when read.
    idealised : bool or None
        The idealised certificate (no network): the design's checks, or for a gains file the
        certificate recomputed from its numbers when an analysis was given (else None).
    warnings : tuple of str
        A gains file whose own verdict differs from the recomputed one.
    network : NetworkCertificate or None
        The network certificate on the file's own network, when obtaining computed it (the design's,
        or the one the file's verdict was compared with); :func:`flown_verdict` reuses it.
    any_order : AnyOrder or None
        ``order: any``: the any-order certificate computed while obtaining the gains (its worst signal
        is the one ``verify`` flies beside a random admissible one).
    """

    deployed: Deployed
    design: Design | NetworkDesign | None = None
    path: str | None = None
    idealised: bool | None = None
    warnings: tuple[str, ...] = ()
    network: NetworkCertificate | None = None
    any_order: AnyOrder | None = None

    @property
    def gains(self) -> Gains:
        return self.deployed.gains

    @property
    def origin(self) -> str:
        """Where the gains come from, as the verification report says it."""
        return f"from {self.path}" if self.path else "designed from the topology"


def obtain_gains(topology: Topology, gains_path: str | Path | None = None, *, analysis: Analysis | None = None,
                 same_topology: bool = False, source: str = "design") -> ObtainedGains:
    """The gains of ``gains_path``, or, without one, those designed now for ``topology``.

    Parameters
    ----------
    topology : Topology
    gains_path : path, optional
        A gains file (any topology's, unless ``same_topology``).
    analysis : Analysis, optional
        The topology's analysis: a gains file's gains are then certified from their numbers
        (:attr:`ObtainedGains.idealised`) and the file's own verdict compared with it, for the
        network the file declares, as ``design`` certified it.
    same_topology : bool
        Refuse a file designed for another version of the topology file (``verify --gains``).
    source : str
        What :attr:`Deployed.source` says of gains designed now.

    Raises
    ------
    ConfigError
        An unreadable gains file, or one for another topology with ``same_topology``.
    TopologyError, InfeasibleError, SolverError, NotCertifiedError
        From the design (:func:`uuvsynth.study.design.design`).
    """
    if not gains_path:
        from .design import design  # cvxpy only when designing

        d = design(topology)
        net = d.certificate.network
        return ObtainedGains(d.deployed(source), design=d, idealised=all(c.passed for c in d.certificate.checks),
                             network=None if net is None else replace(net, margins=None),
                             any_order=d.certificate.any_order)
    path = str(gains_path)
    deployed = load_gains(path, topology) if same_topology else read_gains(path).deployed
    if analysis is None:
        return ObtainedGains(deployed, path=path)
    base = certify_analysis(analysis, deployed)  # from the numbers, never the file's flag
    flown = with_network(base, topology, deployed.gains, analysis.graphs)
    note = recorded_mismatch(deployed, flown.certified)
    return ObtainedGains(deployed, path=path, idealised=base.certified, warnings=(note,) if note else (),
                         network=flown.network, any_order=base.any_order)


@dataclass(frozen=True)
class FlownVerdict:
    """Are the gains certified for the scenario ``verify`` flies: the idealised checks and the network.

    Attributes
    ----------
    certified : bool
        The idealised certificate and, when the scenario has a network, the network certificate.
    network : NetworkCertificate or None
        For the network flown (the options' overrides included); None when it is ideal.
    """

    certified: bool
    network: NetworkCertificate | None


def flown_verdict(topology: Topology, analysis: Analysis, obtained: ObtainedGains,
                  settings: VerifySettings) -> FlownVerdict:
    """The certificate of ``obtained`` gains (obtained with ``analysis``) for the scenario ``settings``:
    the network certificate computed while obtaining them when ``settings`` fly the file's own network
    (it depends on the sensing, the comms and the grid alone), else one for the network flown."""
    from ..certificate.network import network_certificate

    s, own = settings, topology.verify
    if obtained.network is not None and (s.sensing, s.comms, s.dt) == (own.sensing, own.comms, own.dt):
        network = obtained.network
    else:
        network = network_certificate(topology, analysis.graphs, obtained.gains, settings)
    return FlownVerdict(bool(obtained.idealised) and (network is None or network.certified), network)


@dataclass(frozen=True)
class Recertified:
    """One topology file of ``certify --gains``: its certificate, or the error that stopped it.

    Attributes
    ----------
    file : str
    certificate : Certificate or None
        None when ``error`` is set.
    error : UuvsynthError or None
        The file is unreadable, its assumption fails (exit 2), or its network cannot be certified.
    warning : str or None
        The gains file was designed for this topology and its own verdict differs.
    seconds : float
        This file's share of the batch's time.
    """

    file: str
    certificate: Certificate | None
    error: UuvsynthError | None = None
    warning: str | None = None
    seconds: float = 0.0


def recertify_files(gains_path: str | Path, paths) -> list[Recertified]:
    """``certify --gains``: the gains of ``gains_path`` re-certified on every topology file, in one batch.

    Raises
    ------
    ConfigError
        The gains file is unreadable (the topology files' errors are in their results).
    """
    start = time.perf_counter()
    loaded = read_gains(gains_path)
    tops, out = [], {}
    for k, path in enumerate(paths):
        try:
            tops.append((k, load_topology(path)))
        except UuvsynthError as exc:
            out[k] = Recertified(path, None, exc)
    certs = certify_gains(loaded.deployed, [top for _, top in tops])
    each = (time.perf_counter() - start) / max(1, len(paths))
    for (k, top), cert in zip(tops, certs):
        if cert.unreachable:  # SPEC B1/B3: a topology whose assumption fails is an input error (exit 2)
            out[k] = Recertified(top.source, None, ConfigError(assumption_message(top, cert.unreachable)), seconds=each)
            continue
        try:
            cert = with_network(cert, top, loaded.deployed.gains)  # the network the file declares, if any
        except UuvsynthError as exc:
            out[k] = Recertified(top.source, None, exc, seconds=each)
        else:
            note = recorded_mismatch(loaded.deployed, cert.certified) if top.sha256 == loaded.sha256 else None
            out[k] = Recertified(top.source, cert, warning=note, seconds=each)
    return [out[k] for k in range(len(paths))]


def network_with_margins(topology: Topology, analysis: Analysis, gains_path: str | Path | None = None
                         ) -> NetworkCertificate:
    """``analyze --network``: the network certificate of the obtained gains (:func:`obtain_gains`)
    on the network the file declares, with its four margins.

    Raises
    ------
    ConfigError
        The file declares no network (ideal sensing and comms).
    TopologyError
        The assumption fails (no gains to certify).
    """
    from ..certificate.network import network_certificate, network_margins
    from ..graph.spectra import check_assumptions

    s = topology.verify
    if s.ideal_network:
        raise ConfigError(f"{topology.source}: verify.comms: the network certificate needs a network: declare "
                          "verify.sensing or verify.comms (rate, latency or delay)")
    check_assumptions(analysis)
    gains = obtain_gains(topology, gains_path).gains
    net = network_certificate(topology, analysis.graphs, gains)
    if net.period == 0:  # order any: no period to scan margins on (its notes say so)
        return net
    return replace(net, margins=network_margins(topology, analysis.graphs, gains))
