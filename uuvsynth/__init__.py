"""uuvsynth — design and certify DESO-based leader-following consensus controllers for UUV fleets.

The pipeline, one module per stage (imports go one way)::

    config → topology → spectra → synthesis → certificate → models → simulate → verify → report → cli

Quick start::

    import uuvsynth
    top = uuvsynth.load_topology("configs/paper_switching.yaml")
    d = uuvsynth.design(top)
    d.synthesis.L_s, d.synthesis.K_s, d.certificate.certified, d.certificate.monodromy
    v = uuvsynth.verify(top, d.synthesis.gains)      # closed loop, linear and 5-DOF
    v.passed, v.models[1].deso.e_p
"""

from .certificate import Certificate, Check, Design, DwellMap, Monodromy, certify, design, dwell_map, monodromy
from .config import (DesignSettings, Topology, VerifySettings, load_topology, override_design, override_verify,
                     parse_topology)
from .errors import ConfigError, InfeasibleError, SimulationError, SolverError, TopologyError, UuvsynthError
from .report import gains_document, load_gains
from .spectra import Analysis, analyze, check_assumptions
from .models import Plant, VehicleParameters
from .simulate import Run, Trajectory, simulate, simulate_runs
from .synthesis import Gains, Synthesis, synthesize
from .verify import Verification, verify

__version__ = "0.1.0"

__all__ = [
    "Analysis", "Certificate", "Check", "ConfigError", "Design", "DesignSettings", "DwellMap", "Gains",
    "InfeasibleError", "Monodromy", "Plant", "Run", "SimulationError", "SolverError", "Synthesis",
    "Topology", "TopologyError", "Trajectory", "UuvsynthError", "VehicleParameters", "Verification",
    "VerifySettings", "analyze", "certify", "check_assumptions", "design", "dwell_map", "gains_document",
    "load_gains", "load_topology", "monodromy", "override_design", "override_verify", "parse_topology",
    "simulate", "simulate_runs", "synthesize", "verify",
]
