"""The PettingZoo and Gymnasium environments: the ecosystems' own checks, rewards that add up,
seeds that repeat, and the shipped controllers driving them exactly as `evaluate` runs them."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import testbed.envs as envs
from testbed.control.files import load_controller
from testbed.envs.reward import TERMS, RewardWeights
from testbed.episodes.runner import run_episodes

from _support import PAPER_SCENARIOS, SCENARIO_DIR


@pytest.fixture
def flat_file(write_scenario, flat_doc):
    """The flat 30 m test scenario, with a 60 s limit (episodes of at most 600 steps)."""
    flat_doc["limits"]["max_time_s"] = 60.0
    return str(write_scenario(flat_doc))


def test_the_parallel_env_passes_pettingzoo_s_api_and_seed_tests(flat_file) -> None:
    parallel_api_test(envs.parallel_env(scenario=flat_file), num_cycles=200)
    parallel_seed_test(lambda: envs.parallel_env(scenario=flat_file), num_cycles=50)


def test_the_gym_env_passes_check_env_without_a_warning(flat_file) -> None:
    env = gymnasium.make(envs.ENV_ID, scenario=flat_file)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.observation_space.shape == (40,)
    assert env.unwrapped.action_space.shape == (8,)


def test_the_agents_are_the_robots_and_see_their_own_inputs(flat_file) -> None:
    env = envs.parallel_env(scenario=flat_file)
    obs, infos = env.reset(seed=3)
    assert env.agents == [f"robot_{i}" for i in range(4)]
    world = env.world
    for i, a in enumerate(env.agents):
        assert env.observation_space(a).contains(obs[a])
        target = world.scenario.team.target[i]
        start = world.start_positions()[i]
        assert obs[a][0] == pytest.approx(np.hypot(*(target - start)), abs=1e-4)  # d_t
        assert obs[a][9] == 0.0  # no time has passed
    assert env.action_space("robot_0").high[0] == world.scenario.robot.max_speed_mps


def test_the_reward_is_the_sum_of_its_terms_and_the_weights_apply(flat_file) -> None:
    heavy = {"progress": 2.0, "time": 0.5, "energy": 0.01}
    plain, weighted = (envs.parallel_env(scenario=flat_file, reward=w) for w in (None, heavy))
    plain.reset(seed=0)
    weighted.reset(seed=0)
    push = {a: np.array([0.6, 0.6]) for a in plain.agents}
    seen = set()
    for _ in range(120):
        _, r1, _, _, i1 = plain.step(push)
        _, r2, _, _, i2 = weighted.step(push)
        for a in r1:
            t1, t2 = i1[a]["terms"], i2[a]["terms"]
            assert set(t1) == set(TERMS)
            assert r1[a] == pytest.approx(sum(t1.values()), abs=1e-12)
            assert r2[a] == pytest.approx(sum(t2.values()), abs=1e-12)
            for term, w in heavy.items():  # the same episode, each term scaled by its weight
                assert t2[term] == pytest.approx(w / getattr(RewardWeights(), term) * t1[term])
            seen |= {t for t, v in t1.items() if v}
    assert {"progress", "time", "energy"} <= seen  # the team moved, paid and progressed
    with pytest.raises(ValueError, match="unknown reward term 'speed'"):
        envs.parallel_env(scenario=flat_file, reward={"speed": 1.0})
    with pytest.raises(ValueError, match="finite number >= 0"):
        envs.parallel_env(scenario=flat_file, reward={"collision": -1.0})


def test_a_collision_terminates_with_its_reason_and_penalty(write_scenario, flat_doc) -> None:
    flat_doc["terrain"] = {"source": "features", "size_m": 30.0, "resolution_m": 0.5,
                           "base": "flat", "features": [{"shape": "disc", "center": [15.0, 15.0],
                                                         "radius": 2.0, "height_m": 3.0}]}
    env = envs.parallel_env(scenario=str(write_scenario(flat_doc)), plan=False)
    env.reset(seed=0)
    to_centre = {a: np.array([1.0, 1.0]) for a in env.agents}  # straight into the mesa
    for _ in range(600):
        _, rewards, term, trunc, infos = env.step(to_centre)
        if not env.agents:
            break
    assert all(term.values()) and not any(trunc.values())
    assert {i["reason"] for i in infos.values()} == {"collision"}
    assert all(i["terms"]["collision"] == -10.0 for i in infos.values())
    assert env.result.reason == "collision"


def test_the_time_limit_truncates(flat_file) -> None:
    env = envs.parallel_env(scenario=flat_file)
    env.reset(seed=0)
    while env.agents:
        _, _, term, trunc, infos = env.step({})  # no command: the team stands still
    assert all(trunc.values()) and not any(term.values())
    assert infos["robot_0"]["reason"] == "timeout" and env.result.time_s == pytest.approx(60.0)


def test_the_same_seed_gives_the_same_generated_episode_bit_for_bit() -> None:
    def episode(seed: int) -> tuple[str, np.ndarray, list]:
        env = envs.parallel_env(map_size_m=40.0, seeds=(5000, 100), world="orbital")
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(1)
        trace = [obs["robot_0"]]
        for _ in range(40):
            acts = {a: rng.uniform(-1, 1, 2) for a in env.agents}
            obs, rewards, *_ = env.step(acts)
            trace.append(obs["robot_0"])
        return env.world.scenario.name, np.array(trace), env._run.h.pos[:41].copy()

    a, b, c = episode(7), episode(7), episode(8)
    assert a[0] == b[0] and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    assert c[0] != a[0]  # another seed, another map (of the development set 5000-5099)
    assert all(n.startswith("gen-50") for n in (a[0], c[0]))


def test_a_vector_of_eight_gym_envs_runs(flat_file) -> None:
    vec = gymnasium.vector.SyncVectorEnv(
        [lambda: gymnasium.make(envs.ENV_ID, scenario=flat_file) for _ in range(8)])
    obs, _ = vec.reset(seed=list(range(8)))
    assert obs.shape == (8, 40)
    for _ in range(5):
        obs, rewards, term, trunc, _ = vec.step(vec.action_space.sample())
    assert obs.shape == (8, 40) and rewards.shape == (8,) and np.isfinite(rewards).all()
    vec.close()


@pytest.mark.parametrize("label", ["gfs-guided", "apf"])
def test_the_shipped_controllers_drive_the_env_as_evaluate_runs_them(label: str) -> None:
    """Wrapped as per-agent policies, the controllers' own commands give, on the paper's five,
    the trajectories of `evaluate` (its `run_episodes` call), bit for bit."""
    for name in PAPER_SCENARIOS:
        env = envs.parallel_env(scenario=str(SCENARIO_DIR / f"{name}.toml"))
        controller = load_controller(label)[0]
        env.reset(seed=0)
        act = envs.controller_actions(controller, env)
        while env.agents:
            env.step(act(env.agents))
        ref = run_episodes([env.world], load_controller(label)[0], "mujoco",
                           exact_energy=True)[0]
        assert env.result.reason == ref.reason, name
        assert np.array_equal(env.result.robot_pos, ref.robot_pos), name
        assert np.array_equal(env.result.commands, ref.commands), name
        assert np.array_equal(env.result.energy_j, ref.energy_j), name


def test_the_tilt_of_the_reward_is_the_metrics_roll_and_pitch() -> None:
    from scipy.spatial.transform import Rotation

    from testbed.envs.spaces import tilt_deg

    rng = np.random.default_rng(0)
    for _ in range(50):
        ypr = rng.uniform([-np.pi, -0.5, -0.5], [np.pi, 0.5, 0.5])  # yaw, pitch, roll
        q = Rotation.from_euler("ZYX", ypr).as_quat(scalar_first=True)
        assert tilt_deg(q) == pytest.approx(np.degrees(np.abs(ypr[1:]).max()), abs=1e-9)
    assert np.isnan(tilt_deg(np.full(4, np.nan)))


def test_the_example_loop_runs() -> None:
    import subprocess
    import sys

    from _support import REPO

    proc = subprocess.run([sys.executable, str(REPO / "examples" / "random_policy.py"),
                           "--scenario", "test-3", "--steps", "30"], capture_output=True,
                          text=True, timeout=600, cwd=REPO)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert [ln.split(":")[0].strip() for ln in lines] == ["random", "gfs-guided"]
    assert all(ln.endswith("running") for ln in lines)  # 30 steps: neither has ended


def test_a_fault_and_a_team_file_are_options(flat_file) -> None:
    """A sensing fault (the runner's own injector) reaches the agents' observations, not the
    ground truth; a team file gives generated maps its team (eight robots)."""
    plain, noisy = (envs.parallel_env(scenario=flat_file, fault=f)
                    for f in (None, "distance-noise=0.5"))
    (o1, _), (o2, _) = plain.reset(seed=0), noisy.reset(seed=0)
    assert np.array_equal(plain._run.h.pos[0], noisy._run.h.pos[0])  # the same start
    gaps = [abs(float(o1[a][0] - o2[a][0])) for a in plain.agents]  # d_t, as sensed
    assert max(gaps) > 0.01
    eight = envs.parallel_env(team=str(SCENARIO_DIR / "eight-robots.toml"), map_size_m=40.0)
    assert len(eight.possible_agents) == 8
    obs, _ = eight.reset(seed=1)
    assert len(obs) == 8 and eight.world.n_robots == 8
