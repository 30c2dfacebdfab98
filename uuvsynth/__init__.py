"""uuvsynth — design and certify DESO-based leader-following consensus controllers for UUV fleets.

The pipeline, one subpackage per stage (imports go one way; docs/architecture.md)::

    io → graph → lmi → certificate → sim → study → report → cli

Quick start::

    import uuvsynth
    top = uuvsynth.load_topology("configs/paper_switching.yaml")
    d = uuvsynth.design(top)
    d.synthesis.L_s, d.synthesis.K_s, d.certificate.certified, d.certificate.monodromy
    v = uuvsynth.verify(top, d.synthesis.gains)      # closed loop, linear and 5-DOF
    v.passed, v.models[1].deso.e_p

Names are imported on first use, so ``import uuvsynth`` stays light: cvxpy is loaded only when a
design is synthesised, matplotlib only for figures. (So that a function is never shadowed by a
submodule of the same name, no subpackage or top-level module is named like a function exported
here.)
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "sim.actuators": ("Actuators",),
    "certificate.checks": ("certify",),
    "certificate.verdict": ("Certificate", "Check", "CheckKind"),
    "study.design": ("Design", "design"),
    "io.config": ("DesignSettings", "Topology", "load_topology", "override_design", "parse_topology"),
    "errors": ("ConfigError", "InfeasibleError", "SimulationError", "SolverError", "SpectrumError", "TopologyError",
               "UuvsynthError"),
    "sim.models": ("Plant", "VehicleParameters"),
    "certificate.network": ("NetworkCertificate", "network_certificate", "network_margins"),
    "certificate.periodic": ("DwellMap", "Monodromy", "dwell_map", "monodromy"),
    "certificate.recertify": ("Deployed", "certify_gains"),
    "report.gainsfile": ("gains_document",),
    "study.gains": ("load_gains", "obtain_gains", "read_gains"),
    "io.scenario": ("ActuatorSettings", "CommsSettings", "SensingSettings", "StartSettings", "Thresholds",
                 "VerifySettings", "override_verify"),
    "sim.simulation": ("Run", "Trajectory", "simulate", "simulate_runs"),
    "graph.spectra": ("Analysis", "analyze", "check_assumptions"),
    "lmi.channel": ("Gains",),
    "lmi.synthesis": ("Synthesis", "synthesize"),
    "study.verification": ("Verification", "verify"),
    "study.montecarlo": ("MonteCarlo", "monte_carlo"),
    "study.sweep": ("Sweep", "load_sweep", "run_sweep"),
    "study.tune": ("Tuning", "tune"),
    "study.whatif": ("Redesign", "WhatIf", "what_if", "what_if_redesign"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'uuvsynth' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
