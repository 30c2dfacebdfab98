"""io — a cache of results that are costly to recompute, keyed by everything they depend on.

A result is stored under the SHA-256 of its key: what the caller says it depends on (a topology
file's bytes, the settings of the computation), the source of this package and the versions of
the numerical stack — so a changed file, a changed search or another uuvsynth never reuses a stale
result. The cache lives in ``$UUVSYNTH_CACHE`` (a directory; ``off`` disables it), else
``$XDG_CACHE_HOME/uuvsynth``, else ``~/.cache/uuvsynth``. It is a convenience, never a source of
truth: a missing, unreadable or foreign entry is recomputed, and a cache that cannot be written
is simply not written.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import UuvsynthError

CACHE_ENV = "UUVSYNTH_CACHE"


def cache_dir() -> Path | None:
    """Where results are kept (None: the cache is off)."""
    where = os.environ.get(CACHE_ENV)
    if where is not None:
        return None if where.strip().lower() in ("", "off", "0", "false") else Path(where)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "uuvsynth"


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 of this package's source files and of the numerical stack's versions."""
    from .output import versions

    package = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        h.update(path.relative_to(package).as_posix().encode())
        h.update(path.read_bytes())
    h.update(json.dumps(versions(), sort_keys=True).encode())
    return h.hexdigest()


def _path(kind: str, key: dict) -> Path | None:
    root = cache_dir()
    if root is None:
        return None
    digest = hashlib.sha256(json.dumps({"code": code_fingerprint(), **key}, sort_keys=True, default=str).encode())
    return root / kind / f"{digest.hexdigest()}.pickle"


def load(kind: str, key: dict) -> Any | None:
    """The result stored under ``key`` (a JSON-able mapping), or None."""
    path = _path(kind, key)
    if path is None or not path.is_file():
        return None
    try:
        with path.open("rb") as f:
            return pickle.load(f)
    except Exception:  # noqa: BLE001 — a damaged or foreign entry is recomputed, never an error
        return None


def store(kind: str, key: dict, value: Any) -> None:
    """Keep ``value`` under ``key`` (atomically; nothing when the cache is off or cannot be written)."""
    path = _path(kind, key)
    if path is None:
        return
    from .output import write_atomic

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
    except (OSError, pickle.PicklingError, UuvsynthError):
        return
