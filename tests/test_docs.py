"""The product speaks of itself: short front pages, a licence and citation, no process words."""

from __future__ import annotations

import re

import pytest

from _support import REPO

# words of how the project was made, which a user cannot know
PROCESS = re.compile(r"\b(stops?[\s-]+\d+|issues?[\s-]+\d+|sessions?\b|this stop|earlier stops"
                     r"|the last note)|/tmp/|this machine", re.I)
PRODUCT = [REPO / "README.md", REPO / "BENCHMARKS.md", *sorted((REPO / "docs").glob("*.md")),
           *sorted((REPO / "scenarios").glob("*.toml")),
           *sorted((REPO / "src" / "testbed").rglob("*.py")),
           *sorted((REPO / "bench").glob("*.py")), *sorted((REPO / "examples").glob("*.py")),
           *sorted((REPO / "models").glob("*.json")), REPO / "pyproject.toml"]


@pytest.mark.parametrize("name", ["README.md", "BENCHMARKS.md"])
def test_the_front_pages_stay_short(name: str) -> None:
    assert len((REPO / name).read_text(encoding="utf-8")) <= 10_000


@pytest.mark.parametrize("path", PRODUCT, ids=lambda p: str(p.relative_to(REPO)))
def test_no_process_vocabulary(path) -> None:
    hits = [m.group(0) for m in PROCESS.finditer(path.read_text(encoding="utf-8"))]
    assert not hits, hits


def test_the_process_check_bites() -> None:
    for text in ("at stop 22", "since issue 16", "in this session", "/tmp/x", "on this machine",
                 "the stop-21 genome", "stop\n22's run", "before this stop's change",
                 "quoted for earlier stops"):
        assert PROCESS.search(text), text
    assert not PROCESS.search("the robots stop at the target; issues of tilt")


def test_licence_and_citation() -> None:
    assert (REPO / "LICENSE").read_text().startswith("MIT License")
    cff = (REPO / "CITATION.cff").read_text()
    for key in ("cff-version: 1.2.0", "message:", "title:", "authors:", "license: MIT",
                "references:", "doi: \"10.3390/electronics10121499\"", "AAS 21-238"):
        assert key in cff, key
