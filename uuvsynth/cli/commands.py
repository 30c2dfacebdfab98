"""cli — the ``uuvsynth`` command: a thin layer over the Python API (SPEC B3).

Every command turns its options into API calls, prints text (stdout) or one JSON document
(``--json``), and leaves with the exit code of SPEC B3. Errors are caught once, at the boundary
(:func:`uuvsynth.cli.base.guarded`): no traceback reaches the user and no output file is
half-written. The commands are in :mod:`uuvsynth.cli.certify_commands` (design, certify, analyze)
and :mod:`uuvsynth.cli.study_commands` (whatif, verify, sweep, tune); the options they share in
:mod:`uuvsynth.cli.options`.
"""

from __future__ import annotations

import click

from .base import EXIT_INTERNAL, EXIT_USAGE, Cli
from .certify_commands import analyze, certify, design
from .study_commands import sweep, tune, verify, whatif

__all__ = ["EXIT_INTERNAL", "EXIT_USAGE", "main"]


@click.group(cls=Cli, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(package_name="uuvsynth")
def main() -> None:
    """Design and certify DESO consensus controllers for fleets of UUVs.

    Exit codes: 0 success, 1 not certified / a verification check failed, 2 usage or configuration
    error, 3 LMI infeasible or solver failure, 4 simulation failure.
    """


for _command in (design, certify, analyze, whatif, verify, sweep, tune):
    main.add_command(_command)
