"""The documentation: the README's map and the site's nav name the same pages, every page exists, and
the performance page is the rendering of a results file, not a hand-maintained table.

`mkdocs build --strict` (broken links inside docs/, the README snippets the home page includes) runs in
`.ci/run`, which installs the docs extra; these checks need nothing beyond the test extra.
"""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from helpers import ROOT

DOCS = ROOT / "docs"


def _nav() -> list[str]:
    """The pages of mkdocs.yml's nav, in order (read as text: the file holds a python/name tag)."""
    text = (ROOT / "mkdocs.yml").read_text().split("\nnav:\n", 1)[1]
    return re.findall(r"^  - [^:]+: (\S+\.md)$", text, flags=re.MULTILINE)


def test_nav_lists_every_page_once():
    nav = _nav()
    assert len(nav) == len(set(nav))
    assert set(nav) == {p.name for p in DOCS.glob("*.md")}


def test_readme_map_links_every_page_and_only_existing_ones():
    readme = (ROOT / "README.md").read_text()
    linked = re.findall(r"\]\(docs/([^)#]+)", readme)
    assert all((DOCS / name).is_file() for name in linked), linked
    assert set(_nav()) <= set(linked)


def test_readme_first_block_is_the_two_setup_commands():
    """`.ci/run` runs the second line of the README's first ```sh block verbatim."""
    block = (ROOT / "README.md").read_text().split("```sh\n", 1)[1].split("\n```", 1)[0].splitlines()
    assert len(block) == 2
    assert "python3 -m venv" in block[1] and "pytest" in block[1]


@pytest.mark.slow
def test_performance_page_is_generated_from_the_results_file():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--markdown",
                          str(ROOT / "benchmarks" / "results.json")], capture_output=True, text=True, check=True)
    assert out.stdout == (DOCS / "performance.md").read_text()


def test_images_the_pages_show_exist():
    for page in DOCS.glob("*.md"):
        for image in re.findall(r"!\[[^]]*\]\(([^)]+)\)", page.read_text()):
            assert (page.parent / image).is_file(), (page.name, image)
