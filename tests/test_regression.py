"""Regression on final positions: the controller shipped in models/ on the paper's scenarios."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from testbed.controllers import default_controller_path, load_controller
from testbed.fitness import Penalties
from testbed.gfs import GFSController
from testbed.regression import POSITION_TOL_M, compare, file_sha256, final_state, load_goldens

from conftest import PAPER_SCENARIOS, REPO, SCENARIO_DIR

GOLDEN = REPO / "tests" / "golden" / "final_positions.json"


@pytest.fixture(scope="module")
def shipped():  # noqa: ANN201
    path = default_controller_path()
    assert path is not None, "models/controller.json is missing"
    return path, load_controller(str(path))[0]


@pytest.fixture(scope="module")
def goldens():  # noqa: ANN201
    return load_goldens(GOLDEN)


def test_goldens_belong_to_the_shipped_controller(shipped, goldens) -> None:  # noqa: ANN001
    assert goldens["controller_sha256"] == file_sha256(shipped[0]), (
        "models/controller.json changed: run scripts/update_goldens.py")
    assert set(goldens["scenarios"]) == set(PAPER_SCENARIOS)


def test_the_shipped_controller_was_trained_on_the_shipped_scenarios(shipped) -> None:  # noqa: ANN001
    """Its training record names files of this repository whose contents are unchanged (edit a
    training scenario and this fails: the controller must be retrained)."""
    training = json.loads(shipped[0].read_text())["training"]
    assert training["scenarios"] == ["train-1", "train-2"]
    assert training["scenario_files"] == ["scenarios/train-1.toml", "scenarios/train-2.toml"]
    for name, digest in zip(training["scenario_files"], training["scenario_sha256"], strict=True):
        assert file_sha256(REPO / name) == digest, f"{name} changed since the training"


def test_the_shipped_controller_was_trained_with_the_default_penalties(shipped) -> None:  # noqa: ANN001
    """Change a default of `Penalties` and this fails: the controller must be retrained."""
    training = json.loads(shipped[0].read_text())["training"]
    assert training["penalties"] == dataclasses.asdict(Penalties())


@pytest.fixture(scope="module")
def final_states(shipped):  # noqa: ANN001, ANN201
    return {name: final_state(SCENARIO_DIR / f"{name}.toml", shipped[1])
            for name in PAPER_SCENARIOS}


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_final_positions(name: str, final_states, goldens) -> None:  # noqa: ANN001
    """Every scenario ends as recorded, with each robot within a tenth of the tolerance."""
    assert compare(final_states[name], goldens["scenarios"][name]) == []


# The shipped controller (the default training, seed 0) is deflected by an obstacle's tip on
# test-2 into a 4.3 m gap between a one-cell obstacle and a large one, about 21 m from the
# start, and wedges there until the 200 s limit (a 2 m team keeping 1 m from obstacles needs
# 4 m): a known failure, strict, so that a fix shows up.
_KNOWN_FAILURES = {"test-2": "known: wedged in a 4.3 m gap on test-2 (timeout)"}


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=_KNOWN_FAILURES[n]))
    if n in _KNOWN_FAILURES else n for n in PAPER_SCENARIOS])
def test_reaches_the_target(name: str, final_states) -> None:  # noqa: ANN001
    state = final_states[name]
    assert state["reason"] == "success"
    assert max(state["final_error_m"]) <= state["target_tolerance_m"]


def test_a_changed_controller_fails_the_regression(shipped, goldens) -> None:  # noqa: ANN001
    """Move the peak of FIS1's middle speed term, or of its middle turn term, by a tenth of
    the range: the regression check must flag some scenario for each of the two changes."""
    genome = shipped[1].genomes[0]
    for gene in (6, 8):  # FIS1 MF genes: mid speed peak, mid correction-angle peak
        g = genome.copy()
        g[gene] = g[gene] - 0.1 if g[gene] > 0.5 else g[gene] + 0.1
        changed = GFSController(g, shipped[1].universes)
        flagged = [name for name in PAPER_SCENARIOS if compare(
            final_state(SCENARIO_DIR / f"{name}.toml", changed), goldens["scenarios"][name])]
        assert flagged, f"changing gene {gene} passed the regression test"


def test_tolerance_is_a_tenth_of_the_target_tolerance() -> None:
    assert POSITION_TOL_M <= 0.2 / 10 + 1e-12
    assert np.isfinite(POSITION_TOL_M)
