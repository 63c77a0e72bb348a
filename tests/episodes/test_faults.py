"""Injected faults: each does what it names, to the robot and from the time it draws, the
same whatever the batch, and bad fault text is named."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.control.sensing import Observation
from testbed.episodes.faults import FAULT_KINDS, ONSET_SHARE, Fault, fault_draw
from testbed.episodes.runner import run_episodes
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world


class _Spy:
    """Records what it senses; drives every robot by ``command(step)``."""

    name = "spy"

    def __init__(self, command) -> None:  # noqa: ANN001
        self.command, self.seen, self.step = command, [], 0

    def __call__(self, obs: Observation) -> np.ndarray:
        self.seen.append(obs)
        out = np.broadcast_to(self.command(self.step), obs.position.shape).copy()
        self.step += 1
        return out


@pytest.fixture
def worlds(write_scenario, flat_doc):  # noqa: ANN001, ANN201
    flat_doc["limits"] = {**flat_doc.get("limits", {}), "max_time_s": 20.0}
    one = build_world(load_scenario(write_scenario(flat_doc, "one.toml")))
    flat_doc["name"] = "other"
    return one, build_world(load_scenario(write_scenario(flat_doc, "other.toml")))


def _run(worlds, fault, command=lambda k: np.zeros(2), seed=7):  # noqa: ANN001, ANN202
    spy = _Spy(command)
    results = run_episodes(list(worlds), spy, "kinematic", fault=fault, fault_seed=seed)
    return spy, results


@pytest.mark.parametrize(("text", "kind", "value"), [
    ("distance-noise=0.3", "distance-noise", 0.3), ("angle-noise=5", "angle-noise", 5.0),
    ("dead-robot", "dead-robot", 0.0), ("stuck-command", "stuck-command", 0.0),
    ("delay=3", "delay", 3.0)])
def test_fault_text_parses(text: str, kind: str, value: float) -> None:
    fault = Fault.parse(text)
    assert (fault.kind, fault.value) == (kind, value) and fault.label() == text


@pytest.mark.parametrize(("text", "named"), [
    ("sun-storm", "unknown fault 'sun-storm'"), ("distance-noise", "distance-noise=SIGMA_M"),
    ("distance-noise=-1", "> 0"), ("angle-noise=nan", "> 0"), ("delay=1.5", "whole number"),
    ("dead-robot=2", "takes no value"), ("delay=x", "delay=STEPS")])
def test_bad_fault_text_is_named(text: str, named: str) -> None:
    with pytest.raises(ValueError, match=named):
        Fault.parse(text)
    assert set(FAULT_KINDS) == {"distance-noise", "angle-noise", "dead-robot",
                                "stuck-command", "delay"}


def test_draws_are_per_scenario_and_seed() -> None:
    robot, onset = fault_draw(7, "one", 4, 300.0)
    assert (robot, onset) == fault_draw(7, "one", 4, 300.0)
    assert 0 <= robot < 4 and 0.0 <= onset <= ONSET_SHARE * 300.0
    draws = {fault_draw(s, "one", 4, 300.0) for s in range(40)}
    assert len({r for r, _ in draws}) == 4 and len(draws) == 40  # every robot, spread onsets
    assert fault_draw(7, "other", 4, 300.0) != (robot, onset)


@pytest.mark.parametrize("kind", ["dead-robot", "stuck-command"])
def test_a_dead_or_stuck_robot_is_the_drawn_one_from_the_drawn_onset(worlds, kind: str) -> None:
    command = lambda k: np.array([0.3 * math.cos(0.05 * k), 0.3 * math.sin(0.05 * k)])  # noqa: E731
    _, (healthy,) = _run(worlds[:1], None, command)
    _, (faulty,) = _run(worlds[:1], Fault(kind), command)
    robot, onset = fault_draw(7, worlds[0].scenario.name, 4, 20.0)
    k0 = math.ceil(onset / worlds[0].scenario.simulation.control_dt_s - 1e-9)
    n = min(len(healthy.commands), len(faulty.commands)) - 1  # the last step commands none
    others = [i for i in range(4) if i != robot]
    np.testing.assert_array_equal(faulty.commands[:k0], healthy.commands[:k0])
    np.testing.assert_array_equal(faulty.commands[:n, others], healthy.commands[:n, others])
    expected = 0.0 if kind == "dead-robot" else healthy.commands[k0, robot]
    np.testing.assert_array_equal(faulty.commands[k0:n, robot],
                                  np.broadcast_to(expected, (n - k0, 2)))
    assert np.abs(healthy.commands[k0:n, robot] - expected).max() > 0.1  # it did change


@pytest.mark.parametrize(("text", "field", "sd"), [
    ("distance-noise=0.3", "obstacle_distance", 0.3),
    ("distance-noise=0.3", "target_distance", 0.3),
    ("angle-noise=5", "obstacle_angle", math.radians(5)),
    ("angle-noise=5", "target_angle", math.radians(5))])
def test_noise_has_the_asked_spread_and_leaves_the_truth_alone(worlds, text: str, field: str,
                                                               sd: float) -> None:
    """Robots at rest: every step senses the same truth, so the differences are the noise."""
    clean, (truth,) = _run(worlds[:1], None)
    noisy, (result,) = _run(worlds[:1], Fault.parse(text))
    err = np.array([getattr(a, field) - getattr(b, field)
                    for a, b in zip(noisy.seen, clean.seen, strict=False)])
    if "angle" in field:
        err = np.angle(np.exp(1j * err))
    assert err.size >= 800
    assert abs(err.std() / sd - 1.0) < 0.1 and abs(err.mean()) < 0.1 * sd
    # the sensed points move with the sensed distance and angle
    obs = noisy.seen[5]
    point = obs.obstacle if field.startswith("obstacle") else obs.target
    reach = np.hypot(*(point - obs.position).transpose(2, 0, 1))
    dist = obs.obstacle_distance if field.startswith("obstacle") else obs.target_distance
    np.testing.assert_allclose(reach, dist, rtol=1e-12)
    # the collision rule's distance and the records are exact
    np.testing.assert_array_equal(obs.cell_distance, clean.seen[5].cell_distance)
    np.testing.assert_array_equal(result.obstacle_distance, truth.obstacle_distance)
    if field.startswith("target"):  # handed on for a guided robot's own target
        np.testing.assert_allclose(obs.target_error[..., 0 if "distance" in field else 1],
                                   np.angle(np.exp(1j * (getattr(obs, field)
                                                         - getattr(clean.seen[5], field)))),
                                   atol=1e-12)


def test_noise_does_not_depend_on_the_batch(worlds) -> None:
    alone, _ = _run(worlds[1:], Fault.parse("distance-noise=0.3"))
    both, _ = _run(worlds, Fault.parse("distance-noise=0.3"))
    for a, b in zip(alone.seen, both.seen, strict=False):
        np.testing.assert_array_equal(a.obstacle_distance[0], b.obstacle_distance[1])


def test_a_delayed_robot_senses_the_past(worlds) -> None:
    command = lambda k: np.array([0.4, 0.1])  # noqa: E731
    spy, (result,) = _run(worlds[:1], Fault.parse("delay=3"), command)
    for k in (0, 2, 3, 10, 40):
        np.testing.assert_array_equal(spy.seen[k].position, result.robot_pos[max(k - 3, 0),
                                                                              None, :, :2])
        assert spy.seen[k].time_s[0] == pytest.approx(
            k * worlds[0].scenario.simulation.control_dt_s)
