"""The planner-guided GFS shipped in models/: the default controller, on the paper's scenarios.

Its final states are not held to goldens (the reactive controller's are, in
test_regression): what is checked is what the issue asks of it, on every paper scenario, in
MuJoCo: the team arrives, nothing collides, the box stays under the tilt limit, and the
robots keep a margin from obstacles that last-bit differences between machines do not eat.
"""

from __future__ import annotations

import json

import pytest

from testbed.control.files import GUIDED_FILE, default_controller_path, load_controller
from testbed.control.guided import GuidedController
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episodes
from testbed.planning.guide import Guidance
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world
from testbed.training.fitness import Penalties
from testbed.training.steering import parse_guidance, run_guidance

from _support import PAPER_SCENARIOS, REPO, SCENARIO_DIR

SHIPPED = REPO / "models" / GUIDED_FILE


def test_the_guided_gfs_is_the_default_controller() -> None:
    assert default_controller_path() == SHIPPED
    ctrl, source = load_controller(None)
    assert isinstance(ctrl, GuidedController) and source == str(SHIPPED)
    doc = json.loads(SHIPPED.read_text())
    assert doc["training"]["mode"] == "guided" and len(doc["training"]["maps"]) >= 20


def test_the_guided_gfs_was_trained_with_the_default_penalties() -> None:
    """Change a default of `Penalties` and this fails: the main job's file must be remade."""
    recorded = json.loads(SHIPPED.read_text())["training"]["penalties"]
    assert Penalties.recorded(recorded) == Penalties()


def test_the_guided_gfs_is_what_the_default_training_writes() -> None:
    """Trained with the default guidance, and steering with the run-time rules added as the
    default training adds them: change either default and this fails."""
    doc = json.loads(SHIPPED.read_text())
    trained = Guidance.from_dict(doc["training"]["guidance"])
    assert trained == parse_guidance(())
    assert Guidance.from_dict(doc["guidance"]) == run_guidance(trained)
    assert doc["training"]["run_guidance"] == doc["guidance"]
    assert load_controller(str(SHIPPED))[0].guidance.heed_below_plan_m == 0.05


@pytest.fixture(scope="module")
def paper_runs():
    worlds = [build_world(load_scenario(SCENARIO_DIR / f"{n}.toml")) for n in PAPER_SCENARIOS]
    ctrl, _ = load_controller(str(SHIPPED))
    results = run_episodes(worlds, ctrl, "mujoco")
    return {w.scenario.name: episode_metrics(r, w) for w, r in zip(worlds, results, strict=True)}


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_guided_arrives_on_every_paper_scenario(name: str, paper_runs) -> None:
    m = paper_runs[name]
    assert m.success, m.end_note()
    assert not m.collided
    assert max(m.max_abs_roll_deg, m.max_abs_pitch_deg) < 3.0
    # the plan keeps 1.5 m where it can: the robots stay clear of the 1 m threshold
    assert m.min_obstacle_distance_m > 1.1
