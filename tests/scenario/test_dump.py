"""Scenario documents written back as TOML: `tomllib` reads them back unchanged."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from testbed.scenario.dump import to_toml

from _support import FLAT, SCENARIO_FILES


def test_every_kind_of_value_reads_back() -> None:
    doc = {
        "name": 'quote " backslash \\ newline \n tab \t DEL \x7f bell \x07 e-acute \u00e9',
        "int": -3, "float": 1e-05, "neg_zero": -0.0, "big": 1.5e300, "inf": math.inf,
        "minus_inf": -math.inf, "yes": True, "no": False,
        "list": [[1, 2.5], [3, 4]], "empty": [],
        "table": {"k": 1.0, "sub": {"z": "q"}},
        "items": [{"a": 1, "b": [1.0, 2.0]}, {"a": 2, "b": []}],
    }
    assert tomllib.loads(to_toml(doc)) == doc
    assert math.isnan(tomllib.loads(to_toml({"x": math.nan}))["x"])


def test_numpy_values_are_written_as_the_numbers_they_hold() -> None:
    doc = {"f": np.float64(0.1), "i": np.int64(-7), "b": np.bool_(True), "f32": np.float32(0.5),
           "points": np.array([[9.0, 11.0], [11.0, 9.5]]), "nan": np.float64("nan")}
    back = tomllib.loads(to_toml(doc))
    assert back["f"] == 0.1 and back["i"] == -7 and back["b"] is True and back["f32"] == 0.5
    assert back["points"] == [[9.0, 11.0], [11.0, 9.5]] and math.isnan(back["nan"])


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_the_shipped_scenarios_read_back(path) -> None:
    doc = tomllib.loads(path.read_text())
    assert tomllib.loads(to_toml(doc)) == doc


def test_the_fixture_scenario_reads_back() -> None:
    assert tomllib.loads(to_toml(FLAT)) == FLAT


def test_values_toml_cannot_hold_are_refused() -> None:
    with pytest.raises(TypeError, match="NoneType"):
        to_toml({"x": None})
