"""Behavioural regression: the shipped controllers' end, verdict and path ratio, any versions.

For the reactive (models/controller.json) and the guided (models/controller_guided.json)
controller on each paper scenario, in MuJoCo, the episode's end reason and its verdict
(meets the paper) must be those recorded in tests/golden/behaviour.json, and its path ratio
within 1 % of the recorded one. Unlike the goldens of test_regression.py these hold under any
versions of MuJoCo, NumPy and SciPy (the same behaviour, other last bits), so they still run
where the golden comparisons are skipped. After a change meant to alter the behaviour (a
controller, the planner, the episode runner, the metrics), remake the file with

    python scripts/update_goldens.py --behaviour
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from testbed._repo import file_sha256, models_dir, version_differences
from testbed.control.files import load_controller
from testbed.control.gfs import GFSController
from testbed.episodes.runner import run_episode
from testbed.results.regression import (
    BEHAVIOUR_CONTROLLERS,
    BEHAVIOUR_REL_TOL,
    behaviour_record,
    compare_behaviour,
)
from testbed.sim.world import World, build_world

from _support import PAPER_SCENARIOS, REPO

EXPECTED = REPO / "tests" / "golden" / "behaviour.json"
_REMAKE = "python scripts/update_goldens.py --behaviour"


@pytest.fixture(scope="module")
def expected() -> dict:
    return json.loads(EXPECTED.read_text())


def _controller(label: str):
    return load_controller(str(models_dir() / BEHAVIOUR_CONTROLLERS[label]))[0]


@pytest.fixture(scope="module")
def observed(paper_worlds, reactive_paper_episodes, guided_paper_episodes) -> dict:
    """Every shipped controller's behaviour on every paper scenario (the episodes are shared:
    the golden regression runs the reactive ones too)."""
    episodes = {"reactive": reactive_paper_episodes, "guided": guided_paper_episodes}
    return {label: {n: behaviour_record(episodes[label][n], w) for n, w in paper_worlds.items()}
            for label in BEHAVIOUR_CONTROLLERS}


def _expected_behaviour(doc: dict) -> dict:
    return {label: entry["scenarios"] for label, entry in doc["controllers"].items()}


def test_the_expectations_belong_to_the_shipped_controllers(expected) -> None:
    assert set(expected["controllers"]) == set(BEHAVIOUR_CONTROLLERS)
    assert expected["path_ratio_rel_tol"] == BEHAVIOUR_REL_TOL
    for label, file in BEHAVIOUR_CONTROLLERS.items():
        entry = expected["controllers"][label]
        assert entry["file"] == f"models/{file}"
        assert entry["sha256"] == file_sha256(models_dir() / file), (
            f"models/{file} changed: run {_REMAKE}")
        assert set(entry["scenarios"]) == set(PAPER_SCENARIOS)


def test_the_shipped_controllers_behave_as_recorded(observed, expected) -> None:
    """The end reason and verdict of each episode, and its path ratio within 1 %."""
    problems = compare_behaviour(observed, _expected_behaviour(expected))
    versions = version_differences(expected["versions"])
    made = (f"; the expectations were made at {expected['commit']}"
            + (f", with other versions ({'; '.join(versions)})" if versions else ""))
    assert problems == [], (f"behaviour changed (if meant, run {_REMAKE}){made}:\n"
                            + "\n".join(problems))


def _with_threshold(world: World, threshold_m: float) -> World:
    sc = world.scenario
    limits = dataclasses.replace(sc.limits, collision_threshold_m=threshold_m)
    return build_world(dataclasses.replace(sc, limits=limits))


def test_the_behavioural_regression_catches_real_changes(paper_worlds, expected) -> None:
    """A changed gene (FIS1's mid turn peak, by 0.05) and a collision threshold of 1.5 m
    instead of 1 m each change some end of the reactive controller (a 0.01 change of a gene
    is the goldens' to catch: the behaviour stays within these tolerances)."""
    want = {"reactive": expected["controllers"]["reactive"]["scenarios"]}
    ctrl = _controller("reactive")

    def problems(controller, worlds: dict[str, World]) -> list[str]:
        got = {n: behaviour_record(run_episode(w, controller, "mujoco"), w)
               for n, w in worlds.items()}
        return compare_behaviour({"reactive": got}, want)

    genome = ctrl.genomes[0].copy()
    genome[8] += -0.05 if genome[8] > 0.5 else 0.05
    assert problems(GFSController(genome, ctrl.universes), paper_worlds), "gene 8 by 0.05"
    wider = {n: _with_threshold(w, 1.5) for n, w in paper_worlds.items()}
    assert problems(ctrl, wider), "collision threshold 1.5 m"


# compare_behaviour on small made-up records (no episodes)

def _rec(reason: str = "success", verdict: bool | None = True, ratio: float = 1.05) -> dict:
    return {"reason": reason, "verdict": verdict, "path_ratio": ratio}


def _one(got: dict, want: dict | None = None, **kw) -> list[str]:
    return compare_behaviour({"reactive": {"test-1": got}},
                             {"reactive": {"test-1": want or _rec()}}, **kw)


def test_the_same_behaviour_passes() -> None:
    assert _one(_rec()) == []
    assert _one(_rec(ratio=1.05 * 1.009)) == []
    assert _one(_rec(ratio=1.05 * 0.991)) == []
    assert _one(_rec(verdict=None), _rec(verdict=None)) == []
    assert _one(_rec(ratio=math.nan), _rec(ratio=math.nan)) == []


def test_a_path_ratio_exactly_one_percent_off_passes_and_more_fails() -> None:
    want = _rec(ratio=100.0)  # 1 % of it is exactly 1.0 in binary
    assert _one(_rec(ratio=101.0), want) == []
    assert _one(_rec(ratio=99.0), want) == []
    for ratio in (101.0001, 98.9999):
        (problem,) = _one(_rec(ratio=ratio), want)
        assert "test-1" in problem and "path ratio" in problem and "tolerance 1%" in problem
    assert _one(_rec(ratio=102.0), want, rel_tol=0.02) == []


def test_a_path_ratio_that_becomes_nan_fails() -> None:
    assert len(_one(_rec(ratio=math.nan))) == 1
    assert len(_one(_rec(), _rec(ratio=math.nan))) == 1


def test_another_end_or_verdict_fails() -> None:
    (problem,) = _one(_rec(reason="collision"))
    assert "ended with 'collision', expected 'success'" in problem
    (problem,) = _one(_rec(verdict=False))
    assert "meets the paper False, expected True" in problem
    assert len(_one(_rec(reason="timeout", verdict=False, ratio=2.0))) == 3


def test_a_missing_scenario_or_controller_fails() -> None:
    both = {"test-1": _rec(), "test-2": _rec()}
    (problem,) = compare_behaviour({"reactive": {"test-1": _rec()}}, {"reactive": both})
    assert "test-2: no episode" in problem
    (problem,) = compare_behaviour({"reactive": both}, {"reactive": {"test-1": _rec()}})
    assert "test-2: no expectation recorded" in problem
    (problem,) = compare_behaviour({"reactive": both}, {"reactive": both, "guided": both})
    assert problem.startswith("guided controller: nothing observed")
    (problem,) = compare_behaviour({"reactive": both, "guided": both}, {"reactive": both})
    assert problem.startswith("guided controller: nothing expected")
