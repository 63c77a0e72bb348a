"""Shared fixtures: small scenario files written on the fly (helpers: tests/_support.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from testbed.scenario.dump import to_toml

from _support import flat


@pytest.fixture
def flat_doc() -> dict[str, Any]:
    """A deep copy of the flat 30 m test scenario, to edit."""
    return flat()


@pytest.fixture
def write_scenario(tmp_path: Path):
    """Write a scenario document to a TOML file and return its path."""
    counter = {"n": 0}

    def write(doc: dict[str, Any], name: str | None = None) -> Path:
        counter["n"] += 1
        path = tmp_path / (name or f"scenario{counter['n']}.toml")
        path.write_text(to_toml(doc), encoding="utf-8")
        return path

    return write
