"""The network certificate (ρ_net of both laws on the network ``verify`` flies) and its margins, on
the realistic 4-follower config and on a 1,000-follower fleet, against the idealised certificate of
the same topology."""

from __future__ import annotations

import time

import numpy as np
from common import Result, best_of, realistic, slow_gains, target

import uuvsynth
from uuvsynth.io.config import parse_topology


@target
def network_certificate_4(args) -> Result:
    """ρ_net of both laws on the realistic network against the idealised certificate of the same file."""
    from uuvsynth.certificate.network import network_certificate
    from uuvsynth.certificate.recertify import certify_gains

    top, graphs, dep = realistic()
    ideal = best_of(lambda: certify_gains(dep, [top]), repeat=5)
    net = best_of(lambda: network_certificate(top, graphs, dep.gains), repeat=5)
    return Result("network_certificate_4",
                  f"network certificate of the realistic 4-follower config ({net * 1e3:.0f} ms)",
                  f"its idealised certificate (certify_gains, {ideal * 1e3:.1f} ms)", net / ideal, "×",
                  "≤ 0.3 s absolute", net <= 0.3)


@target
def network_margins_4(args) -> Result:
    """The four margins (stable gains: every scan runs far) against the idealised certificate."""
    from uuvsynth.certificate.network import network_margins
    from uuvsynth.certificate.recertify import certify_gains

    top, graphs, dep = realistic()
    gains = slow_gains(uuvsynth.analyze(top).lambda0)  # certified on this network
    ideal = best_of(lambda: certify_gains(dep, [top]), repeat=5)
    seconds = best_of(lambda: network_margins(top, graphs, gains), repeat=1)
    return Result("network_margins_4", f"four network margins of the realistic config, stable gains ({seconds:.2f} s)",
                  f"its idealised certificate ({ideal * 1e3:.1f} ms)", seconds / ideal, "×", "≤ 5 s absolute",
                  seconds <= 5.0)


@target
def network_certificate_1000(args) -> Result:
    """A fixed 1,000-follower random geometric fleet on the realistic network: matrix-free Arnoldi.

    Two gain sets, each certified for both laws, (57) and (101): the target is timed on slow gains
    (observer poles at −0.2 1/s, controller poles at −0.5 1/s at λ₀; ρ_net 0.876 on the 4-follower
    fleet); the file's paper-strict γ = 0.01 gains are reported beside them. Peak memory:
    tracemalloc's peak over a second certificate of the slow gains (NumPy reports its buffers to it).
    """
    import tracemalloc

    from scipy.spatial import cKDTree

    from uuvsynth.certificate.network import network_certificate
    from uuvsynth.certificate.recertify import Deployed, certify_gains

    pts = np.random.default_rng(5).uniform(0, 1, (1000, 2))
    pairs = cKDTree(pts).query_pairs(0.06, output_type="ndarray")
    doc = {"followers": 1000, "edges": [[int(i) + 1, int(j) + 1] for i, j in pairs], "leader": list(range(1, 1001, 10)),
           "verify": {"dt": 0.002, "sensing": {"rate": 10, "latency": 0.1}, "comms": {"rate": 5, "delay": 0.2}},
           "design": {"paper_strict": True, "gamma": 0.01}}
    top = parse_topology(doc, "rgg1000.yaml")
    d = uuvsynth.design(top)
    dep = Deployed(d.synthesis.gains, 0.0, 0.0)
    ideal = best_of(lambda: certify_gains(dep, [top]), repeat=1)
    clear = slow_gains(d.analysis.lambda0)

    def timed(gains):
        t = time.perf_counter()
        net = network_certificate(top, d.analysis.graphs, gains)
        return time.perf_counter() - t, net

    def radii(net) -> str:
        return ", ".join(f"{law} " + (f"ρ_net {r.rho:.5f} ({r.method.value})" if r.rho is not None
                                      else f"ρ_net {r.unresolved()}")
                         for law, r in (("(57)", net.deso), ("(101)", net.baseline)))

    seconds, stable = timed(clear)
    marginal_s, marginal = timed(d.synthesis.gains)
    tracemalloc.start()
    timed(clear)
    gb = tracemalloc.get_traced_memory()[1] / 2**30
    tracemalloc.stop()
    decided = stable.deso.rho is not None and stable.baseline.rho is not None
    return Result("network_certificate_1000", f"network certificate, 1,000-follower RGG, both laws, slow gains "
                  f"({seconds:.1f} s, peak {gb:.2f} GB: {radii(stable)}); paper-strict gains ({marginal_s:.1f} s: "
                  f"{radii(marginal)})", f"its idealised certificate ({ideal:.2f} s)", seconds / ideal, "×",
                  "≤ 30 s, ≤ 2 GB, decided (slow gains)", decided and seconds <= 30 and gb <= 2)
