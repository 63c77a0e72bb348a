"""The yardstick is one: no controller's successful path on the paper's scenarios is more than
1 % shorter than the lattice planner's plan that paths are measured against."""

from __future__ import annotations

import pytest

from testbed.control.apf import APFController
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episodes
from testbed.planning.follow import PlanFollower, TimedPath
from testbed.results.benchmark import PLAN_SPEED_MPS
from testbed.results.yardstick import plan_for

SHORTEST = 0.99  # a successful path over the yardstick's, at least


@pytest.fixture(scope="module")
def yardsticks(paper_worlds) -> dict:
    return {name: plan_for(w) for name, w in paper_worlds.items()}


@pytest.fixture(scope="module")
def others(paper_worlds, yardsticks) -> dict:
    """The APF's and the plan tracker's episodes (the GFS ones are shared fixtures)."""
    worlds = list(paper_worlds.values())
    follower = PlanFollower([TimedPath.of(yardsticks[n], PLAN_SPEED_MPS) for n in paper_worlds])
    return {label: dict(zip(paper_worlds, run_episodes(worlds, ctrl, "mujoco"), strict=True))
            for label, ctrl in (("apf", APFController()), ("planner", follower))}


def test_every_paper_scenario_has_a_yardstick(yardsticks) -> None:
    assert all(plan is not None for plan in yardsticks.values())


def test_no_successful_path_is_shorter_than_the_yardstick(
        paper_worlds, yardsticks, others, reactive_paper_episodes,
        guided_paper_episodes) -> None:
    """Every controller that succeeds drives at least 0.99 of the plan's total robot path (the
    plan tracker a little less than the plan, as its lag rounds the corners)."""
    episodes = {"gfs-reactive": reactive_paper_episodes, "gfs-guided": guided_paper_episodes,
                **others}
    ratios, checked = {}, 0
    for label, runs in episodes.items():
        for name, result in runs.items():
            m = episode_metrics(result, paper_worlds[name])
            if m.success:
                checked += 1
                ratios[(label, name)] = m.path_length_total_m / yardsticks[name].length_m
    assert checked >= 12, ratios  # most of the 20 episodes succeed, so the check bites
    short = {k: round(v, 4) for k, v in ratios.items() if v < SHORTEST}
    assert not short, short
