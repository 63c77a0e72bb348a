"""Fixtures of the training tests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture
def small(write_scenario, flat_doc) -> Path:
    """A quick training scenario: flat 30 m map, one small mesa, 40 s."""
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [13.0, 13.0], "radius": 1.5, "height_m": 1.5}]
    flat_doc["limits"]["max_time_s"] = 40
    return write_scenario(flat_doc, "small.toml")
