"""The subpackages are the pipeline: every import inside uuvsynth runs one way, from a stage to an
earlier one (docs/architecture.md); rooms are joined by public names only, and the network
certificate is entered by its door.

Each module's imports — at the top and inside functions, relative and absolute — are read with
``ast`` and resolved to the stage they name; importing a later stage fails. ``errors`` is shared by
every stage, and the package's ``__init__`` only names what it exports (loaded on first use).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "uuvsynth"
STAGES = ("io", "graph", "lmi", "certificate", "sim", "study", "report", "cli")
SHARED = {"errors", "__init__", "__version__"}  # errors, and what the package itself defines


def stage_of(dotted: str) -> str | None:
    """The stage of ``uuvsynth.<dotted>``, or None for the shared modules."""
    head = dotted.split(".")[0]
    if head in SHARED or head == "":
        return None
    assert head in STAGES, f"uuvsynth.{head} belongs to no stage"
    return head


def imports(path: Path, root: Path = PACKAGE) -> list[tuple[str, tuple[str, ...]]]:
    """``(module, names)`` of every uuvsynth import of ``path`` (a file below ``root``): the module as
    a dotted name below the package, and the names taken from it (empty for ``import m``)."""
    parts = path.relative_to(root).with_suffix("").parts
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            names = tuple(a.name for a in node.names)
            if node.level:
                base = list(parts[:-1])[: len(parts) - node.level]
            elif node.module and node.module.split(".")[0] == "uuvsynth":
                base = node.module.split(".")[1:]
            else:
                continue
            if node.level and node.module:
                found.append((".".join(base + [node.module]), names))
            elif base:
                found.append((".".join(base), names))
            else:  # from uuvsynth import x / from .. import x: x is a stage or a name of __init__
                found += [(name, ()) for name in names]
        elif isinstance(node, ast.Import):
            found += [(a.name.partition(".")[2], ()) for a in node.names if a.name.split(".")[0] == "uuvsynth"]
    return found


def imported(path: Path, root: Path = PACKAGE) -> set[str]:
    """The uuvsynth modules ``path`` (a file below ``root``) imports, as dotted names below the package."""
    return {module for module, _ in imports(path, root)}


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE)


def stage_dir(path: Path) -> str:
    """The stage a module belongs to: the first folder below the package."""
    return path.relative_to(PACKAGE).parts[0]


def test_every_module_is_in_a_stage():
    flat = {p.stem for p in PACKAGE.glob("*.py")}
    assert flat == {"__init__", "__main__", "errors"}, "a module outside the stage packages"
    assert {stage_dir(p) for p in MODULES} == set(STAGES)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_run_one_way(path):
    own = STAGES.index(stage_dir(path))
    for target in imported(path):
        stage = stage_of(target)
        if stage is not None:
            assert STAGES.index(stage) <= own, f"{path.relative_to(PACKAGE)} imports the later stage uuvsynth.{target}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_private_name_crosses_a_module(path):
    """A name with a leading underscore is its module's own: no other module imports it."""
    for module, names in imports(path):
        private = [n for n in names if n.startswith("_")]
        assert not private, f"{path.relative_to(PACKAGE)} imports {', '.join(private)} from uuvsynth.{module}"


DOOR = "certificate.network"


OUTSIDE = [p for p in MODULES if not p.relative_to(PACKAGE).as_posix().startswith("certificate/network/")]


@pytest.mark.parametrize("path", OUTSIDE, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_the_network_certificate_is_entered_by_its_door(path):
    """Outside ``certificate/network/`` the network certificate is imported from the package (its
    ``__init__``), never from one of its modules."""
    inside = [m for m in imported(path) if m.startswith(DOOR + ".")]
    assert not inside, f"{path.relative_to(PACKAGE)} imports {', '.join(inside)} past the door uuvsynth.{DOOR}"


def test_the_resolver_sees_a_reversed_import(tmp_path):
    """The check can fail: an import of a later stage, relative or absolute, is found, and so are a
    private name and a module behind the network certificate's door."""
    probe = tmp_path / "graph" / "probe.py"
    probe.parent.mkdir()
    probe.write_text("from .spectra import analyze, _private\n\ndef f():\n    from ..sim import models\n"
                     "    import uuvsynth.report.plots\n    from ..certificate.network.period import lifted\n")
    assert imported(probe, tmp_path) == {"graph.spectra", "sim", "report.plots", "certificate.network.period"}
    assert ("graph.spectra", ("analyze", "_private")) in imports(probe, tmp_path)
    nested = tmp_path / "certificate" / "network" / "probe.py"
    nested.parent.mkdir(parents=True)
    nested.write_text("from ...lmi.laws import LAWS\nfrom .model import LoopModel\n")
    assert imported(nested, tmp_path) == {"lmi.laws", "certificate.network.model"}
