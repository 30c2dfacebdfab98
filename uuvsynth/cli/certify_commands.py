"""cli — the commands of the certificate: ``design``, ``certify`` and ``analyze``.

Each parses its options, calls the library and prints what the report stage formats; the exit
code is the result's (SPEC B3).
"""

from __future__ import annotations

import time
from pathlib import Path

import click

from ..errors import ConfigError, UuvsynthError
from ..io.config import DESIGN_PATHS, load_topology, override_design
from .base import echo_json, guarded, warn
from .options import design_options, gains_option, json_option, with_flags


@click.command(epilog="""\b
Examples:
  uuvsynth design configs/paper_switching.yaml
  uuvsynth design configs/ring8.yaml -o ring8.gains.json --observer-decay 1
  uuvsynth design configs/paper_fixed.yaml --paper-strict --json""")
@click.argument("topology", type=click.Path(dir_okay=False))
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False),
              help="Gains file to write (YAML, or JSON if it ends in .json). Default: TOPOLOGY-STEM.gains.yaml here.")
@json_option("Print the gains document as JSON instead of a summary.")
@design_options
@guarded
def design(topology, output, as_json, design):
    """Synthesise the DESO gain L and consensus gain K for TOPOLOGY, certify them, write the gains.

    Exit 0 when certified, 1 when the gains were written but are not certified.
    """
    from ..io.output import dumps, write_atomic
    from ..report import certification, gainsfile
    from ..study.design import design as run_design

    top = load_topology(topology)
    settings = with_flags(override_design, top.design, design, DESIGN_PATHS)
    d = run_design(top, settings)
    output = output or f"{Path(topology).stem}.gains.yaml"
    if settings.for_network:
        doc, text = gainsfile.network_gains_document(d), certification.network_design_text
    elif settings.for_any_order:
        doc, text = gainsfile.order_gains_document(d), certification.order_design_text
    else:
        doc, text = gainsfile.gains_document(d), certification.design_text
    write_atomic(output, dumps(doc, output))
    if as_json:
        echo_json(doc)
    else:
        click.echo(text(d, output))
    return d.exit_code


@click.command(epilog="""\b
Examples:
  uuvsynth certify configs/*.yaml
  uuvsynth certify configs/*.yaml --junit certify.xml      # CI: publish the JUnit file
  uuvsynth certify --gains deployed.gains.yaml configs/*.yaml   # do these gains still hold?""")
@click.argument("topologies", nargs=-1, required=True, type=click.Path(dir_okay=False))
@gains_option("Re-certify these deployed gains against each TOPOLOGY (any topology: the hash need not "
              "match) instead of designing new ones. NumPy only, no solver.")
@json_option("Print [{file, certified, exit_code, reasons}] as JSON (with --gains also lambda0, decay, monodromy).")
@click.option("--junit", type=click.Path(dir_okay=False), help="Also write a JUnit XML report to this file.")
@guarded
def certify(topologies, gains_path, as_json, junit):
    """Certify each TOPOLOGY file: design and certify, or with --gains re-certify deployed gains.

    One line per file and a total. The exit code is the worst over the files (0 all certified,
    1 some not certified, 2/3 errors). Nothing is written except the JUnit file.
    """
    from ..io.output import write_atomic
    from ..report.certification import Report

    batch = Report()
    outcomes = _recertified(gains_path, topologies) if gains_path else _designed(topologies)
    for outcome in outcomes:
        batch.add(outcome)
        if not as_json:
            click.echo(batch.line(outcome))
    if junit:
        write_atomic(junit, batch.junit())
    if as_json:
        echo_json(batch.json_document())
    else:
        click.echo(batch.summary())
    return batch.exit_code


def _designed(paths):
    """``certify TOPOLOGY…``: each file designed and certified, as it completes."""
    from ..report.certification import Outcome, design_outcome, follow_up_text
    from ..study.design import design as run_design

    for path in paths:
        start = time.perf_counter()
        try:
            yield design_outcome(path, run_design(load_topology(path)), time.perf_counter() - start)
        except UuvsynthError as exc:
            yield Outcome(path, exc.exit_code, (f"{exc}{follow_up_text(exc.follow_up)}",),
                          seconds=time.perf_counter() - start)


def _recertified(gains_path: str, paths):
    """``certify --gains``: every file re-certified from the gains' numbers, in one batch."""
    from ..report.certification import recertified_outcome
    from ..study.gains import recertify_files

    results = recertify_files(gains_path, paths)
    warn(*(r.warning for r in results))
    return [recertified_outcome(r) for r in results]


@click.command(epilog="""\b
Examples:
  uuvsynth analyze configs/example1.yaml             # spectrum, then exit 2: 3, 4 unreachable
  uuvsynth analyze configs/paper_switching.yaml --dwell-map
  uuvsynth analyze configs/paper_switching.yaml --dwell-map --dwell-range 0.05 3 --points 300 --json
  uuvsynth analyze configs/ring8.yaml --suggest 3          # links or pins that raise λ0 most
  uuvsynth analyze examples/scale/ring10000.yaml --full-spectrum --json > spectrum.json
  uuvsynth analyze examples/any_order/paper_any.yaml --worst-order   # the worst admissible signal, as a schedule""")
@click.argument("topology", type=click.Path(dir_okay=False))
@json_option()
@click.option("--dwell-map", "with_map", is_flag=True,
              help="Switching sets: ρ(Φ_obs), ρ(Φ_ctl) over a range of common dwell times, with the stable ranges.")
@click.option("--dwell-range", nargs=2, type=float, default=(0.02, 4.0), show_default=True, metavar="MIN MAX",
              help="Range of common dwell times for --dwell-map (s).")
@click.option("--points", type=click.IntRange(2, 100000), default=200, show_default=True,
              help="Grid points of --dwell-map.")
@click.option("--suggest", "suggest_count", type=click.IntRange(1, 100), metavar="K",
              help="Up to K added links or pins per mode that most raise λ0 (greedy, first-order ranked, recomputed).")
@click.option("--full-spectrum", "full", is_flag=True,
              help="List every eigenvalue of every mode, however large (dense, O(n³) per component).")
@click.option("--network", "with_network", is_flag=True,
              help="The network certificate of the gains on the file's verify.sensing/comms, with its four margins "
                   "(largest delay and latency, smallest rates keeping ρ_net < 1).")
@click.option("--worst-order", "worst_order", is_flag=True,
              help="order: any: the any-order certificate of the gains and the worst admissible signal found, "
                   "as a schedule a topology file can hold.")
@gains_option("With --network or --worst-order: these deployed gains (any gains file). Default: design them now.")
@guarded
def analyze(topology, as_json, with_map, dwell_range, points, suggest_count, full, with_network, worst_order,
            gains_path):
    """Spectra of H per mode with their components, λ_min and λ̄, and the paper's assumptions.

    Exit 0 when the assumption holds, 2 (after printing the analysis) when it does not.
    """
    from ..graph.spectra import analyze as run_analyze
    from ..graph.spectra import check_assumptions
    from ..report import analysis as report

    top = load_topology(topology)
    analysis = run_analyze(top, full_spectrum=full)
    doc = report.analysis_document(analysis, full)
    text = [report.analysis_text(analysis, full)]
    parts = ((with_map, lambda: _dwell_map(top, analysis, dwell_range, points)),
             (suggest_count, lambda: _suggestions(top, analysis, suggest_count)),
             (with_network, lambda: _network(top, analysis, gains_path)),
             (worst_order, lambda: _worst_order(top, analysis, gains_path)))
    for key, (asked, part) in zip(("dwell_map", "suggestions", "certificate", "any_order"), parts):
        if asked:
            doc[key], lines = part()
            text += lines
    if as_json:
        echo_json(doc)
    else:
        click.echo("\n".join(text))
    check_assumptions(analysis)
    return 0


def _dwell_map(top, analysis, dwell_range, points):
    """``analyze --dwell-map``: the monodromy radii over the asked range of common dwell times."""
    import numpy as np

    from ..certificate.periodic import dwell_map
    from ..graph.spectra import check_assumptions
    from ..lmi.synthesis import synthesize
    from ..report.analysis import dwell_map_document, dwell_map_text

    lo, hi = dwell_range
    if top.schedule is None:
        raise ConfigError(f"{top.source}: --dwell-map needs a switching set (modes with a schedule)")
    if top.schedule.order == "any":
        raise ConfigError(f"{top.source}: schedule.order: --dwell-map scans a cyclic sequence's common dwell; for "
                          "every admissible order use --worst-order")
    if not 0 < lo < hi:
        raise ConfigError(f"--dwell-range: need 0 < MIN < MAX, got {lo:g} {hi:g}")
    check_assumptions(analysis)
    syn = synthesize(analysis.lambda0, top.design, switching=True)
    m = dwell_map(analysis, syn.L_s, syn.K_s, np.linspace(lo, hi, points))
    return dwell_map_document(m), [dwell_map_text(m)]


def _suggestions(top, analysis, count: int):
    """``analyze --suggest K``: the links or pins that raise λ0 most, and λ0 with all of them."""
    from ..graph.suggest import suggest
    from ..report.analysis import suggestions_document, suggestions_text

    picks = suggest(top, count)
    return suggestions_document(picks), [suggestions_text(picks, analysis, count)]


def _worst_order(top, analysis, gains_path):
    """``analyze --worst-order``: the any-order certificate of the gains and the worst signal found."""
    from ..certificate.anyorder import any_order_certificate
    from ..graph.spectra import check_assumptions
    from ..report.certification import any_order_document, worst_order_lines
    from ..study.gains import obtain_gains

    if top.schedule is None or top.schedule.order != "any":
        raise ConfigError(f"{top.source}: schedule.order: --worst-order searches every admissible order: declare "
                          "order: any with a window")
    check_assumptions(analysis)
    obtained = obtain_gains(top, gains_path)
    ao = obtained.any_order or any_order_certificate(analysis.graphs, top.schedule, obtained.gains)
    return any_order_document(ao), worst_order_lines(ao)


def _network(top, analysis, gains_path):
    """``analyze --network``: the network certificate of the gains with its margins."""
    from ..report.certification import network_document, network_lines
    from ..study.gains import network_with_margins

    net = network_with_margins(top, analysis, gains_path)
    return {"network": network_document(net)}, network_lines(net)
