"""io — what this machine can hold: refuse at once, in one line, what would not fit.

The estimates are coarse but safe-sided models of what each stage keeps in memory, so that a typo
such as ``followers: 100000000`` is an immediate exit 2 saying the size and the limit, not minutes
of silence followed by the out-of-memory killer:

* analysis and design: about ``DESIGN_BYTES`` per follower and per edge of each mode (names, edge
  lists, the structure matrices in CSR, the eigensolver's work vectors);
* simulation: about ``STATE_BYTES`` per stacked row (the state, the RK4 stages and their
  temporaries) and, when whole trajectories are recorded, ``RECORD_BYTES`` per row and record;
* a whole spectrum of a component of n followers (``analyze --full-spectrum``): ``DENSE_BYTES · n²``
  (the dense block, its LAPACK copy and workspace);
* the time grid: at most ``MAX_GRID_STEPS`` steps of ``verify.dt`` (about 5.5 hours at 1 ms).

The memory limit is 75 % of the machine's physical memory.
"""

from __future__ import annotations

import os

from ..errors import ConfigError

DESIGN_BYTES = 500
STATE_BYTES = 6_000
RECORD_BYTES = 500
DENSE_BYTES = 24
MAX_GRID_STEPS = 20_000_000
MEMORY_SHARE = 0.75
FALLBACK_MEMORY = 16 * 2**30  # when the platform does not say


def memory_limit() -> int:
    """Bytes uuvsynth allows itself: a share of the physical memory."""
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        total = FALLBACK_MEMORY
    return int(MEMORY_SHARE * total)


def _gb(x: float) -> str:
    return f"{x / 2**30:.3g} GB"


def _check(need: float, where: str, what: str, fix: str) -> None:
    limit = memory_limit()
    if need > limit:
        raise ConfigError(f"{where}: {what} needs about {_gb(need)}, more than the {_gb(limit)} this machine allows "
                          f"({MEMORY_SHARE:.0%} of its memory); {fix}")


def check_design(where: str, followers: int, edges_per_mode: list[int]) -> None:
    """Refuse a topology whose analysis would not fit in memory."""
    need = DESIGN_BYTES * sum(followers + e for e in edges_per_mode or [0])
    _check(need, where, f"a topology of {followers:,} followers and {sum(edges_per_mode):,} links",
           "split the fleet or use fewer modes")


def check_dense_spectrum(where: str, size: int) -> None:
    """Refuse a dense eigen-decomposition that would not fit in memory."""
    _check(DENSE_BYTES * float(size) ** 2, where, f"the whole spectrum of a component of {size:,} followers",
           "ask for λ_min and λ_max alone: they are computed without the whole spectrum")


def check_simulation(where: str, rows: int, records: int, record: bool) -> None:
    """Refuse a simulation whose state (and records) would not fit in memory."""
    need = STATE_BYTES * rows + (RECORD_BYTES * rows * records if record else 0)
    what = f"simulating {rows:,} vehicle rows" + (f" with {records:,} whole records" if record else "")
    _check(need, where, what, "record less often (verify.record_dt), fewer runs, or no whole trajectories "
                              "(figures, saved runs)" if record else "fewer runs or followers")


def check_steps(where: str, duration: float, dt: float) -> None:
    """Refuse a time grid longer than ``MAX_GRID_STEPS`` steps."""
    steps = duration / dt
    if steps > MAX_GRID_STEPS:
        raise ConfigError(f"{where}: {duration:g} s at dt = {dt:g} s is {steps:.3g} time steps, more than the "
                          f"{MAX_GRID_STEPS:.0e} uuvsynth simulates; shorten the run or raise dt")
