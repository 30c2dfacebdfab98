"""report — documents and text of certificates: a design's, the network's, and the ``certify`` batch.

Nothing here computes control quantities; it formats what the earlier stages returned. The gains
file is :mod:`uuvsynth.report.gainsfile`, ``analyze`` is :mod:`uuvsynth.report.analysis`, ``whatif``
is :mod:`uuvsynth.report.whatif`, verification reports are :mod:`uuvsynth.report.verification`;
files are written by :func:`uuvsynth.io.output.write_atomic`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..io.output import fmt, plain, vec
from .analysis import describe_topology

if TYPE_CHECKING:
    from ..certificate.network import NetworkCertificate
    from ..certificate.verdict import Certificate
    from ..study.design import Design
    from ..study.gains import Recertified
    from ..study.netdesign import NetworkDesign


def radius_document(r) -> dict:
    """A :class:`~uuvsynth.certificate.radius.Radius`: ρ, how it was obtained and, when it is not
    resolved (ρ null), what is known."""
    doc = {"rho": r.rho, "method": r.method.value}
    if r.rho is None:
        doc["unresolved"] = r.unresolved()
    elif r.bound is not None:
        doc["lower_bound"] = r.bound
    return doc


def radius_text(r, digits: str = ".4g") -> str:
    """ρ in words: the number, ``≥ x`` from a verified eigenpair, or ``not resolved after k products``."""
    if r.rho is None:
        return r.unresolved()
    return f"≥ {r.bound:{digits}}" if r.bound is not None else f"{r.rho:{digits}}"


FOLLOW_UPS = {"suggest": "; `uuvsynth analyze {0} --suggest 3` proposes links or pins that raise it",
              "dwell-map": " (`uuvsynth analyze {0} --dwell-map`)",
              "redesign": "; run `uuvsynth design {0}` again (or `uuvsynth certify --gains {1} {0}` to check them "
                          "against it)",
              "recertify": "; `uuvsynth certify --gains` re-certifies a changed topology directly",
              "worst-order": " (`uuvsynth analyze {0} --worst-order` prints the worst signal found as a schedule)"}


def follow_up_text(hint) -> str:
    """The command that runs a hint's follow-up, as it is appended to the hint (or to an error)."""
    return "" if hint is None or hint.follow_up is None else FOLLOW_UPS[hint.follow_up].format(*hint.args)


def hint_text(hint) -> str:
    """A :class:`~uuvsynth.certificate.verdict.Hint` in words, with the command of its follow-up."""
    return hint.text + follow_up_text(hint)


def network_document(net: NetworkCertificate) -> dict:
    """``certificate.network``: ρ_net of (57) per ``period`` seconds, its verdict, and (101) beside it."""
    deso = radius_document(net.deso)
    return {
        "certified": net.certified, "rho": deso.pop("rho"), "period": net.period, "method": deso.pop("method"),
        **deso, "limit": net.deso.limit, "size": net.deso.size, "rate": net.rate, "network": net.network,
        "loss": net.loss, "mean_square_rho": net.mean_square_rho,
        "margins": None if net.margins is None else margins_document(net.margins), "predicted": net.predicted,
        "baseline": radius_document(net.baseline),
        "notes": list(net.notes),
    } | ({} if net.every_order is None else {"every_order": {k: bound_document(b) for k, b in net.every_order.items()}})


def network_lines(net: NetworkCertificate) -> list[str]:
    """Text of the network certificate: one line per quantity."""
    def rho(r) -> str:
        if r.rho is None:
            return f"undecided ({r.method.value}, {r.size:,} states: {r.unresolved()})"
        return f"{radius_text(r)} ({r.method.value}, {r.size} states)"

    verdict = "certified" if net.certified else "NOT certified"
    if net.every_order is not None:
        lines = [f"  network ({net.network}), every admissible order: worst growth rate — law (57) "
                 f"{net.every_order['deso'].verdict}"]
        lines += [bound_line(b) for b in net.every_order.values()]
    elif net.period == 0:  # order any out of reach: the reason is ρ's
        lines = [f"  network ({net.network}), every admissible order: {net.deso.why} — NOT certified"]
    else:
        lines = [f"  network ({net.network}): ρ_net = {rho(net.deso)} per {net.period:g} s — {verdict} (ρ_net < "
                 f"{net.deso.limit:g})",
                 f"  network, comparison law (101): ρ_net = {rho(net.baseline)}"]
    ms = net.mean_square_rho
    if net.loss:
        lines.append(f"  network, mean-square ρ under {100 * net.loss:g} % packet loss: " + (
            "not computed — loss is covered by Monte-Carlo only (`verify --runs N`)" if ms is None else
            f"{ms:.4g} per {net.period:g} s (E‖x‖² " + ("shrinks)" if ms < 1 else "grows: NOT mean-square stable)")))
    if net.margins is not None:
        lines += [f"  {margin_line(name, m)}" for name, m in net.margins.items()]
    if net.predicted is not None:
        lines.append(f"  network, predicted noise error (worst vehicle): e_p rms {fmt(net.predicted['e_p_rms'])} m, "
                     f"e_d rms {fmt(net.predicted['e_d_rms'])}")
    lines += [f"  network note: {n}" for n in net.notes]
    return lines


MARGIN_NAMES = {"delay": "comms delay", "comms_rate": "comms rate", "latency": "sensing latency",
                "sensing_rate": "sensing rate"}


def margin_line(name: str, m) -> str:
    """``delay margin 0.085 s — this network: 0.2 s`` and the like (a :class:`uuvsynth.certificate.network.Margin`)."""
    if m.value is None:
        first = "0 s" if m.unit == "s" else "the fastest rate scanned"
        what = f"none (not certified even at {first})"
    elif m.above:
        what = f"{m.label} {m.unit} (every point scanned is certified)"
    else:
        what = f"{m.label} {m.unit}"
    current = "continuous" if m.current is None else f"{m.current:g} {m.unit}"
    return f"{MARGIN_NAMES[name]} margin {what} — this network: {current}"


def margins_document(margins) -> dict:
    """``certificate.network.margins``: a number, ``"none"`` or ``"> max"`` (``"< min"`` for rates) each."""
    return {name: (m.value if m.value is not None and not m.above else m.label) for name, m in margins.items()}


def any_order_document(ao) -> dict:
    """``certificate.any_order``: per error system the interval [lower, upper] (1/s) on the worst growth
    rate over every admissible signal, its verdict, and the worst signal found as a cyclic schedule."""
    return {"window": ao.window, "states": ao.states, "certified": ao.certified,
            "systems": {k: bound_document(b) for k, b in ao.bounds.items()}}


def bound_document(b) -> dict:
    """One system's any-order bound: lower, upper (null: not proven), verdict, how, and the worst signal
    found as a cyclic schedule."""
    from ..certificate.anyorder import witness_schedule

    w = b.witness
    return {"lower": b.lower, "upper": b.upper, "verdict": b.verdict, "method": b.method, "seconds": b.seconds,
            "worst_signal": None if w is None else {"schedule": witness_schedule(w, b.names), "rho": w.rho,
                                                    "period": w.period}}


def any_order_lines(ao) -> list[str]:
    """Text of the any-order certificate: one line per error system."""
    from ..certificate.anyorder import SYSTEMS

    lines = [f"  every order (window {ao.window:g} s; {ao.states} automaton states): worst growth rate over every "
             "admissible signal, 1/s"]
    for key, what in SYSTEMS:
        b = ao.bounds.get(key)
        if b is not None:
            lines.append(bound_line(b, what, ao.names))
    return lines


def bound_line(b, what: str | None = None, names=()) -> str:
    """One error system's any-order bound: ``[lower, upper] 1/s — verdict; lower attained by: …; upper
    proven by: …``."""
    from ..certificate.anyorder import witness_text

    names = names or b.names
    return (f"    {what or b.system}: [{b.lower:.4g}, {b.upper_text}] 1/s — {b.verdict}; lower attained by "
            f"{witness_text(b.witness, names)}; upper proven by {b.method}")



def worst_order_lines(ao) -> list[str]:
    """``analyze --worst-order``: the certificate's lines, then the worst signal as a ``schedule:`` to paste."""
    from ..certificate.anyorder import witness_schedule

    w = ao.worst
    if w is None:
        return any_order_lines(ao) + ["  no periodic admissible signal was tried"]
    s = witness_schedule(w, ao.names)
    sequence, dwell = ", ".join(s["sequence"]), ", ".join(f"{d:g}" for d in s["dwell"])
    return any_order_lines(ao) + [
        f"  worst signal found: ρ = {w.rho:.6g} per {w.period:g} s (rate {w.rate:.4g} 1/s); as a schedule, for "
        "`uuvsynth certify` to check:",
        f"    schedule: {{sequence: [{sequence}], dwell: [{dwell}], order: cyclic}}"]


def monodromy_document(mono) -> dict:
    """``certificate.monodromy``: ρ and rate (1/s) of each error system over one period; an unresolved ρ
    is null with what is known beside it."""
    doc = {"rho_obs": mono.rho_obs, "rho_ctl": mono.rho_ctl, "period": mono.period,
           "rate_obs": mono.rate_obs, "rate_ctl": mono.rate_ctl}
    for key, r in (("obs", mono.obs), ("ctl", mono.ctl)):
        if r.rho is None:
            doc[f"unresolved_{key}"] = r.unresolved()
        elif r.bound is not None:
            doc[f"lower_bound_{key}"] = r.bound
    return doc


def monodromy_text(mono) -> str:
    """``monodromy over 2 s: ρ_obs = 0.2233, ρ_ctl = 0.2637 (rates −0.75, −0.666 1/s)``, or what is known."""
    rates = [f"{r:.4g}" for r in (mono.rate_obs, mono.rate_ctl) if r is not None]
    return (f"monodromy over {mono.period:g} s: ρ_obs = {radius_text(mono.obs, '.4f')}, "
            f"ρ_ctl = {radius_text(mono.ctl, '.4f')}" + (f" (rates {', '.join(rates)} 1/s)" if rates else ""))


def certificate_document(cert: Certificate) -> dict:
    mono = cert.monodromy
    doc = {
        "certified": cert.certified,
        "reasons": list(cert.reasons),
        "checks": [
            {"name": c.name, "value": c.value, "limit": c.limit, "passed": c.passed, "detail": c.detail}
            for c in cert.checks
        ],
        "monodromy": None if mono is None else monodromy_document(mono),
        "notes": list(cert.notes),
        "hints": [hint_text(h) for h in cert.hints],
    }
    if cert.network is not None:  # files without a network section: the document is unchanged
        doc["network"] = network_document(cert.network)
    if cert.any_order is not None:
        doc["any_order"] = any_order_document(cert.any_order)
    return doc


def design_text(d: Design, output: str | None = None) -> str:
    syn, s, cert = d.synthesis, d.synthesis.settings, d.certificate
    sym = "λ_min(H)" if d.analysis.topology.schedule is None else "λ̄"
    lines = [
        describe_topology(d.analysis.topology),
        f"  {sym} = {d.analysis.lambda0:.6f} (mode {d.analysis.lambda0_mode})",
        f"  observer {syn.observer.equation}:   L_s = {vec(syn.L_s)}   (decay α_o = {s.alpha_o:g} 1/s)",
        f"  controller {syn.controller.equation}: K_s = {vec(syn.K_s)}   (decay α_c = {s.alpha_c:g} 1/s)",
        f"  γ = {s.gamma:g}, objective {s.objective}, formulation {s.formulation}, {s.solver} "
        f"tolerance {s.tolerance:g}, margin ε = {s.margin:g}",
    ]
    for c in cert.checks:
        if c.kind.decay:
            lines.append(f"  {'ok  ' if c.passed else 'FAIL'} {c.name}: max Re eig = {c.value:.5g} (limit {c.limit:g})")
    if cert.monodromy is not None:
        lines.append(f"  {monodromy_text(cert.monodromy)}")
    if cert.any_order is not None:
        lines += any_order_lines(cert.any_order)
    if cert.network is not None:
        lines += network_lines(cert.network)
    lines += [f"  note: {n}" for n in cert.notes]
    passed = sum(c.passed for c in cert.checks)
    lines.append(f"  checks: {passed}/{len(cert.checks)} passed")
    lines += [f"  not certified: {r}" for r in cert.reasons]
    lines += [f"  hint: {hint_text(h)}" for h in cert.hints]
    verdict = "CERTIFIED" if cert.certified else "NOT CERTIFIED"
    lines.append(f"{verdict}" + (f" — gains written to {output}" if output else ""))
    return "\n".join(lines)


def network_design_text(d: NetworkDesign, output: str | None = None) -> str:
    """Chosen gains, ρ_net, margins, predicted e_p, peak input and the frontier."""
    from ..study.netdesign import DOF

    c = d.chosen
    what = (f"triple observer pole at −{c.params['observer_pole']:g}, double controller pole at "
            f"−{c.params['controller_pole']:g} 1/s at λ0" if c.family == "poles" else
            "LMIs with " + ", ".join(f"{k} = {v:g}" for k, v in c.params.items()))
    run = sum(x.e_p is not None for x in d.candidates)
    lines = [describe_topology(d.analysis.topology),
             f"  for_network: {len(d.candidates)} candidates, {run} run, {d.seconds:.1f} s of {d.budget:g} s"
             + ("" if d.complete else " — search cut short (its budget or its moves): best of those run")
             + (" — reused: the earlier search of this file, unchanged" if d.reused else ""),
             f"  chosen: {what}",
             f"  L_s = {vec(c.gains.L_s)}   (certified decay α_o = {c.alpha_o:.4g} 1/s)",
             f"  K_s = {vec(c.gains.K_s)}   (certified decay α_c = {c.alpha_c:.4g} 1/s)",
             (f"  predicted e_p = {c.objective:.4g} m (noise RMS {c.noise:.4g} + linear run {c.e_p:.4g}); "
             f"ρ_net ≤ {d.rho_max:.4g} needed for a 100-fold contraction")]
    if d.limit is not None:
        lines.append(f"  peak input ({c.sigmas:.3g}σ + run) per DOF: " + ", ".join(
            f"{n} {p:.3g}/{lim:.3g}" for n, p, lim in zip(DOF, c.peak, d.limit)))
    lines += network_lines(d.certificate.network)
    lines.append("  frontier (ρ_net → predicted e_p): " + "; ".join(
        f"{x.rho:.4g} → {x.objective:.4g} m" for x in d.frontier))
    lines.append("CERTIFIED" + (f" — gains written to {output}" if output else ""))
    return "\n".join(lines)


def order_design_text(d, output: str | None = None) -> str:
    """``design`` with ``design.for_any_order``: the chosen gains, their any-order bounds and the search."""
    lines = [describe_topology(d.analysis.topology),
             f"  for_any_order: {len(d.candidates)} candidate gains, {d.seconds:.1f} s of {d.budget:g} s"
             + ("" if d.complete else " — search cut short by its budget: best of those bounded")]
    for c, sym, what in ((d.observer, "L_s", "estimation error (59)"), (d.controller, "K_s", "tracking error (61)")):
        lines.append(f"  {c.part} ({candidate_family(c)}): {sym} = {vec(c.gain)}   ({what}: worst rate over every "
                     f"admissible signal in [{c.lower:.4g}, {c.upper:.4g}] 1/s)")
    cert = d.certificate
    if cert.any_order is not None:
        lines += any_order_lines(cert.any_order)
    if cert.network is not None:
        lines += network_lines(cert.network)
    lines += [f"  note: {n}" for n in cert.notes]
    lines += [f"  not certified: {r}" for r in cert.reasons]
    lines += [f"  hint: {hint_text(h)}" for h in cert.hints]
    lines.append(("CERTIFIED" if cert.certified else "NOT CERTIFIED")
                 + (f" — gains written to {output}" if output else ""))
    return "\n".join(lines)


def candidate_family(c) -> str:
    """A gain of a search in words: ``triple pole at −0.5 1/s at λ0`` or ``LMIs, α_o = 2, α_c = 0.5, γ = 1``."""
    if c.family == "poles":
        (key, pole), = c.params.items()
        return f"{'triple' if key == 'observer_pole' else 'double'} pole at −{pole:g} 1/s at λ0"
    return "LMIs, " + ", ".join(f"{k} = {v:g}" for k, v in c.params.items())


@dataclass(frozen=True)
class Outcome:
    """What happened to one file: its exit code (SPEC B3), why, and what a line and JSON show."""

    file: str
    exit_code: int
    reasons: tuple[str, ...] = ()
    summary: str = ""  # what the line shows after the file name
    document: dict = field(default_factory=dict)  # more JSON fields
    seconds: float = 0.0

    @property
    def certified(self) -> bool:
        return self.exit_code == 0


def _any_order_summary(ao) -> str:
    """``  every order: obs [0.1647, 1.777], ctl [-0.4087, 0.4949] 1/s refuted``."""
    if ao is None:
        return ""
    parts = [f"{short} [{ao.bounds[k].lower:.4g}, {ao.bounds[k].upper_text}]"
             for k, short in (("observer", "obs"), ("tracking", "ctl"))]
    verdict = "certified" if ao.certified else "refuted" if ao.refuted else "undecided"
    return f"  every order: {', '.join(parts)} 1/s, {verdict}"


def design_outcome(file: str, d: Design, seconds: float) -> Outcome:
    """``certify TOPOLOGY``: the design's verdict."""
    mono, net = d.certificate.monodromy, d.certificate.network
    rho = f"  ρ_obs = {radius_text(mono.obs, '.4f')}  ρ_ctl = {radius_text(mono.ctl, '.4f')}" if mono else ""
    rho += _any_order_summary(d.certificate.any_order)
    doc = {} if net is None else {"network": network_document(net)}
    if d.certificate.any_order is not None:
        doc["any_order"] = any_order_document(d.certificate.any_order)
    return Outcome(file, d.exit_code, d.certificate.reasons, f"λ0 = {d.analysis.lambda0:.6f}{rho}{_net_summary(net)}",
                   doc, seconds=seconds)


def _net_summary(net: NetworkCertificate | None) -> str:
    if net is None:
        return ""
    if net.every_order is not None:
        b = net.every_order["deso"]
        return f"  network, every order: [{b.lower:.4g}, {b.upper_text}] 1/s, {b.verdict}"
    if net.period == 0:
        return "  network, every order: out of reach"
    rho = "undecided" if net.deso.rho is None else radius_text(net.deso, ".4f")
    return f"  ρ_net = {rho} per {net.period:g} s"


def gains_outcome(cert: Certificate, seconds: float) -> Outcome:
    """``certify --gains GAINS TOPOLOGY``: the deployed gains' verdict, with the achieved decays."""
    mono = cert.monodromy
    decay = (f"decay obs {fmt(cert.decay_obs, 4)} (≥ {cert.alpha_o:g}), ctl {fmt(cert.decay_ctl, 4)} "
             f"(≥ {cert.alpha_c:g}) 1/s")
    rho = f", ρ_obs = {radius_text(mono.obs, '.4f')}, ρ_ctl = {radius_text(mono.ctl, '.4f')}" if mono else ""
    rho += _any_order_summary(cert.any_order).replace("  every order", ", every order")
    doc = {"lambda0": cert.lambda0,
           "decay": {"observer": cert.decay_obs, "controller": cert.decay_ctl},
           "monodromy": None if mono is None else {k: v for k, v in monodromy_document(mono).items()
                                                   if not k.startswith("rate_")}}
    if cert.network is not None:
        doc["network"] = network_document(cert.network)
    if cert.any_order is not None:
        doc["any_order"] = any_order_document(cert.any_order)
    return Outcome(cert.file, cert.exit_code, cert.reasons, f"λ0 = {cert.lambda0:.6g}, {decay}{rho}"
                   f"{_net_summary(cert.network)}", doc, seconds)


def recertified_outcome(r: Recertified) -> Outcome:
    """``certify --gains``: one topology file's result, or the error that stopped it."""
    if r.error is not None:
        return Outcome(r.file, r.error.exit_code, (str(r.error),), seconds=r.seconds)
    return gains_outcome(r.certificate, r.seconds)


@dataclass
class Report:
    """Outcomes of a batch; the worst exit code is the run's (Black's ``Report`` pattern)."""

    outcomes: list[Outcome] = field(default_factory=list)

    def add(self, outcome: Outcome) -> None:
        self.outcomes.append(outcome)

    @property
    def exit_code(self) -> int:
        return max((o.exit_code for o in self.outcomes), default=0)

    def line(self, o: Outcome) -> str:
        if o.exit_code == 0:
            return f"PASS   {o.file}  {o.summary}"
        if o.exit_code == 1:
            return f"FAIL   {o.file}  " + (f"{o.summary}: " if o.summary else "") + "; ".join(o.reasons)
        return f"ERROR  {'; '.join(o.reasons)} (exit {o.exit_code})"  # the message names the file

    def summary(self) -> str:
        n = len(self.outcomes)
        ok = sum(o.exit_code == 0 for o in self.outcomes)
        bad = sum(o.exit_code == 1 for o in self.outcomes)
        return f"{n} file{'s' if n != 1 else ''}: {ok} certified, {bad} not certified, {n - ok - bad} errors"

    def json_document(self) -> list[dict]:
        return plain([{"file": o.file, "certified": o.certified, "exit_code": o.exit_code, "reasons": list(o.reasons),
                       **o.document} for o in self.outcomes])

    def junit(self) -> bytes:
        """JUnit XML: one test case per file; not certified is a failure, exit 2–4 an error."""
        import xml.etree.ElementTree as ET

        failures = sum(o.exit_code == 1 for o in self.outcomes)
        errors = sum(o.exit_code > 1 for o in self.outcomes)
        suite = ET.Element("testsuite", name="uuvsynth certify", tests=str(len(self.outcomes)),
                           failures=str(failures), errors=str(errors),
                           time=f"{sum(o.seconds for o in self.outcomes):.3f}")
        for o in self.outcomes:
            case = ET.SubElement(suite, "testcase", classname="uuvsynth.certify", name=o.file, time=f"{o.seconds:.3f}")
            if o.exit_code == 1:
                ET.SubElement(case, "failure", message="not certified").text = "\n".join(o.reasons)
            elif o.exit_code > 1:
                ET.SubElement(case, "error", message=f"exit code {o.exit_code}").text = "\n".join(o.reasons)
        return ET.tostring(suite, encoding="utf-8", xml_declaration=True) + b"\n"
