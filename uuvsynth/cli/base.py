"""cli — what every command shares: the error boundary, JSON on stdout, warnings and progress on stderr.

Errors are caught once, here: a :class:`~uuvsynth.errors.UuvsynthError` prints its one-line message
on stderr and exits with its code; anything else is a bug, reported in one line with exit code 70
(set ``UUVSYNTH_DEBUG=1`` for the traceback). No traceback reaches the user.
"""

from __future__ import annotations

import functools
import os
import sys
import time
from contextlib import contextmanager

import click

from ..errors import ConfigError, UuvsynthError

EXIT_INTERNAL = 70  # not in SPEC B3: a bug in uuvsynth, never a property of the input
EXIT_USAGE = 2


class Cli(click.Group):
    """The command group, with click's usage errors as one line (and exit 2) like every other error."""

    def main(self, *args, standalone_mode: bool = True, **kwargs):
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kwargs)
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
        except click.ClickException as exc:
            click.echo(f"uuvsynth: error: {exc.format_message()}", err=True)
            sys.exit(EXIT_USAGE)
        except click.Abort:
            click.echo("uuvsynth: aborted", err=True)
            sys.exit(1)
        sys.exit(code or 0)


def guarded(fn):
    """Catch errors once at the CLI boundary: one line on stderr, the documented exit code."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            code = fn(*args, **kwargs)
        except UuvsynthError as exc:
            from ..report.certification import follow_up_text

            click.echo(f"uuvsynth: error: {exc}{follow_up_text(exc.follow_up)}", err=True)
            sys.exit(exc.exit_code)
        except (click.exceptions.Exit, click.ClickException, click.Abort, SystemExit):
            raise
        except Exception as exc:  # a bug: say so in one line, keep the traceback for debugging
            if os.environ.get("UUVSYNTH_DEBUG"):
                raise
            msg = str(exc).splitlines()[0] if str(exc) else ""
            click.echo(f"uuvsynth: internal error ({type(exc).__name__}: {msg}); please report it "
                       "(UUVSYNTH_DEBUG=1 shows the traceback)", err=True)
            sys.exit(EXIT_INTERNAL)
        sys.exit(code or 0)

    return wrapper


def echo_json(doc) -> None:
    """One JSON document on stdout."""
    from ..io.output import dumps

    click.echo(dumps(doc), nl=False)


def warn(*notes: str | None) -> None:
    """A warning line on stderr per note (None: nothing to say)."""
    for note in notes:
        if note:
            click.echo(f"uuvsynth: warning: {note}", err=True)


def check_workers(workers: int | None) -> None:
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {workers}")


class ProgressBar:
    """Progress of a long simulation on stderr: only on a terminal, only once a run passes 2 s."""

    DELAY = 2.0

    def __init__(self, label: str):
        self.label = label
        self.start = time.perf_counter()
        self.shown = False
        self.tty = sys.stderr.isatty()

    def __call__(self, fraction: float) -> None:
        if not self.tty or time.perf_counter() - self.start < self.DELAY:
            return
        filled = int(30 * fraction)
        click.echo(f"\r{self.label} [{'#' * filled}{'.' * (30 - filled)}] {100 * fraction:3.0f}%", err=True, nl=False)
        self.shown = True

    def close(self) -> None:
        if self.shown:
            click.echo(err=True)


@contextmanager
def progress(label: str):
    """A :class:`ProgressBar` for the block, its line ended however the block ends."""
    bar = ProgressBar(label)
    try:
        yield bar
    finally:
        bar.close()
