"""Regression on final positions: the controller shipped in models/ on the paper's scenarios."""

from __future__ import annotations

import numpy as np
import pytest

from testbed.controllers import default_controller_path, load_controller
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


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_final_positions(name: str, shipped, goldens) -> None:  # noqa: ANN001
    state = final_state(SCENARIO_DIR / f"{name}.toml", shipped[1])
    assert state["reason"] == "success"
    assert max(state["final_error_m"]) <= state["target_tolerance_m"]
    assert compare(state, goldens["scenarios"][name]) == []


def test_a_changed_controller_fails_the_regression(shipped, goldens) -> None:  # noqa: ANN001
    """Move the peak of FIS1's middle speed term, or of its middle turn term, by a tenth of
    the range: the regression check must flag train-1 for each of the two changes."""
    genome = shipped[1].genomes[0]
    for gene in (6, 8):  # FIS1 MF genes: mid speed peak, mid correction-angle peak
        g = genome.copy()
        g[gene] = g[gene] - 0.1 if g[gene] > 0.5 else g[gene] + 0.1
        state = final_state(SCENARIO_DIR / "train-1.toml", GFSController(g, shipped[1].universes))
        assert compare(state, goldens["scenarios"]["train-1"]), (
            f"changing gene {gene} passed the regression test")


def test_tolerance_is_a_tenth_of_the_target_tolerance() -> None:
    assert POSITION_TOL_M <= 0.2 / 10 + 1e-12
    assert np.isfinite(POSITION_TOL_M)
