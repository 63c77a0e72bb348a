"""The genetic fuzzy controller: valid decoding, stopping, decentralization, files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from testbed.control.files import controller_dict, load_controller
from testbed.control.fis.evaluate import evaluate
from testbed.control.fis.matlab import parse_matlab_fis, to_matlab_fis
from testbed.control.fis.reference import skfuzzy_evaluate
from testbed.control.genome import (
    GENES_PER_FIS,
    N_GENES,
    Universes,
    decode,
    expert_genome,
    fis_pair,
    initial_population,
    structures,
)
from testbed.control.gfs import GFSController
from testbed.control.sensing import Observation
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world

U = Universes()

# scikit-fuzzy 0.5.0 calls np.maximum with three positional arguments (deprecated in NumPy 2.4)
pytestmark = pytest.mark.filterwarnings("ignore:Passing more than 2 positional:DeprecationWarning")


def test_genome_counts_match_paper() -> None:
    assert N_GENES == 74
    assert GENES_PER_FIS == 37  # 10 MF genes + 27 rule genes per FIS: 20 + 54 in all


@settings(max_examples=200, deadline=None)
@given(arrays(np.float64, N_GENES, elements=st.floats(0.0, 1.0)))
def test_any_genome_decodes_to_a_valid_fis(genome: np.ndarray) -> None:
    d = decode(genome, U)  # FISParams validates ordering, ranges and term indices
    for params, structure in zip((d.target, d.obstacle), structures(U), strict=True):
        mfs = params.input_mfs[0]
        assert np.all(np.diff(mfs, axis=-1) >= 0)
        out = params.output_mfs[0]
        assert np.all(np.diff(out, axis=-1) > 0)
        assert np.all((params.consequents >= 0) & (params.consequents < 3))
        assert np.all((params.weights >= 0) & (params.weights <= 1))
        # every input in its universe fires some input term
        for j, var in enumerate(structure.inputs):
            xs = np.linspace(var.lo, var.hi, 101)
            a, b, c = mfs[j, :, 0][:, None], mfs[j, :, 1][:, None], mfs[j, :, 2][:, None]
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                up = np.where(b > a, (xs - a) / (b - a), (xs >= a).astype(float))
                down = np.where(c > b, (c - xs) / (c - b), (xs <= c).astype(float))
            mu = np.clip(np.minimum(up, down), 0, 1)
            assert np.all(mu.max(axis=0) > 0)


def test_bad_genome_rejected() -> None:
    with pytest.raises(ValueError, match="74 genes"):
        decode(np.zeros(10), U)


def _obs(d_t, a_t, d_o, a_o, heading=None) -> Observation:
    d_t = np.asarray(d_t, dtype=float).reshape(1, -1)
    n = d_t.shape[1]
    shape = (1, n)
    heading = np.zeros(shape) if heading is None else np.asarray(heading).reshape(shape)
    pos = np.zeros((1, n, 2))
    return Observation(position=pos, velocity=np.zeros((1, n, 2)), heading=heading,
                       target=pos, target_distance=d_t,
                       target_angle=np.asarray(a_t, dtype=float).reshape(shape),
                       obstacle=pos, obstacle_distance=np.asarray(d_o, dtype=float).reshape(shape),
                       obstacle_angle=np.asarray(a_o, dtype=float).reshape(shape),
                       cell_distance=np.asarray(d_o, dtype=float).reshape(shape),
                       episode=np.arange(1), time_s=np.zeros(1))


def test_speed_reaches_zero_at_the_target() -> None:
    """Whole output triangles: the low speed term alone defuzzifies to exactly 0."""
    ctrl = GFSController(expert_genome())
    y1, y2 = ctrl.fis_outputs(_obs([0.0, 0.05, 0.0], [0.3, -2.0, 3.0], [8.0, 20.0, 8.0],
                                   [1.0, 1.0, -3.0]))
    assert y1[0, 0] == 0.0 and y1[2, 0] == 0.0
    assert 0.0 < y1[1, 0] < 0.1  # 5 cm out: creeping in
    assert np.all(y2[:, 0] == 0.0)  # no obstacle nearby: no avoidance speed
    cmd = ctrl(_obs([0.0], [0.3], [8.0], [1.0]))
    assert np.all(cmd == 0.0)


def test_mirror_symmetry_and_directions() -> None:
    ctrl = GFSController(expert_genome())
    left = ctrl(_obs([10.0], [0.8], [20.0], [0.0]))[0, 0]
    right = ctrl(_obs([10.0], [-0.8], [20.0], [0.0]))[0, 0]
    np.testing.assert_allclose(left * [1, -1], right, atol=1e-12)
    assert left[1] > 0  # target to the left (positive angle): turn left
    # obstacle close, dead ahead, target behind it: the avoidance term points backwards
    cmd = ctrl(_obs([30.0], [0.0], [1.2], [0.0]))[0, 0]
    y1, y2 = ctrl.fis_outputs(_obs([30.0], [0.0], [1.2], [0.0]))
    assert y2[0, 0] > y1[0, 0]
    assert cmd[0] < 0


def test_a_robot_that_does_not_heed_its_obstacle_drives_by_fis1_alone() -> None:
    """``heed`` False drops exactly FIS2's term, per robot; True changes nothing."""
    ctrl = GFSController(expert_genome())
    obs = _obs([3.0, 3.0], [0.4, -0.9], [1.2, 1.5], [0.2, -0.3], heading=[0.5, -1.0])
    both = ctrl(obs)
    np.testing.assert_array_equal(ctrl(obs, heed=np.array([[True, True]])), both)
    y1, y2 = ctrl.fis_outputs(obs)
    assert np.all(y2[:, 0] > 0.1)  # both robots' FIS2 terms are there to drop
    cmd = ctrl(obs, heed=np.array([[False, True]]))
    direction = 0.5 + 1.0 * y1[0, 1]  # heading + sign(alpha_t) beta_t
    np.testing.assert_allclose(cmd[0, 0], y1[0, 0] * np.array([np.cos(direction),
                                                               np.sin(direction)]))
    np.testing.assert_array_equal(cmd[0, 1], both[0, 1])


def test_decentralized() -> None:
    """Changing robot 3's inputs never changes robot 1's command."""
    ctrl = GFSController(expert_genome())
    rng = np.random.default_rng(0)
    base = [rng.uniform(0, 30, 4), rng.uniform(-3, 3, 4), rng.uniform(0, 10, 4),
            rng.uniform(-3, 3, 4), rng.uniform(-3, 3, 4)]
    a = ctrl(_obs(*base))
    changed = [v.copy() for v in base]
    for v in changed:
        v[2] = v[2] * 0.3 + 1.0
    b = ctrl(_obs(*changed))
    np.testing.assert_array_equal(a[0, [0, 1, 3]], b[0, [0, 1, 3]])
    assert not np.allclose(a[0, 2], b[0, 2])


def test_batched_genomes_drive_their_own_episodes() -> None:
    pop = initial_population(3, seed=1)
    ctrl = GFSController(pop)
    obs = _obs(np.tile([12.0, 3.0], 3)[:6], np.zeros(6), np.full(6, 2.0), np.full(6, 0.5))
    fields = {k: v.reshape(3, 2, *v.shape[2:]) for k, v in obs.__dict__.items()
              if k not in ("episode", "time_s") and v is not None}
    obs = Observation(**fields, episode=np.arange(3), time_s=np.zeros(3))
    cmd = ctrl(obs)
    for e in range(3):
        single = GFSController(pop[e])
        sub = obs.subset(np.array([e]))
        np.testing.assert_array_equal(cmd[e], single(Observation(
            **{**sub.__dict__, "episode": np.arange(1), "time_s": np.zeros(1)}))[0])
    # a subset of the episodes (the ones still running) gets bitwise the same commands
    part = ctrl(obs.subset(np.array([0, 2])))
    np.testing.assert_array_equal(part, cmd[[0, 2]])


def test_exports_agree_with_skfuzzy_and_matlab() -> None:
    """The controller's FISs, exported to scikit-fuzzy, give the same outputs (1e-6)."""
    rng = np.random.default_rng(3)
    for genome in (expert_genome(), rng.random(N_GENES)):
        for fis, structure in zip(fis_pair(genome, U), structures(U), strict=True):
            hi = [v.hi for v in structure.inputs]
            x = rng.uniform(0, 1, size=(40, 2)) * hi
            ours, fired = evaluate(structure, fis.params, x)
            ref = skfuzzy_evaluate(fis, x, n_points=8001)
            ok = fired & np.isfinite(ref).all(axis=1)
            assert ok.sum() > 20
            np.testing.assert_allclose(ours[ok], ref[ok], atol=1e-6)
            back = parse_matlab_fis(to_matlab_fis(fis, "f"))
            np.testing.assert_array_equal(back.params.output_mfs, fis.params.output_mfs)
            np.testing.assert_array_equal(back.params.consequents, fis.params.consequents)


def test_controller_file_round_trip(tmp_path) -> None:
    g = initial_population(2, seed=5)[1]
    doc = controller_dict(g, U, {"note": "test"})
    path = tmp_path / "c.json"
    path.write_text(json.dumps(doc))
    ctrl, _ = load_controller(str(path))
    np.testing.assert_array_equal(ctrl.genomes[0], g)
    assert set(doc["fis"]) == {"target", "obstacle"}


@pytest.mark.parametrize("bad, msg", [
    ({"type": "gfs", "genome": [0.5] * 3}, "74 numbers"),
    ({"type": "gfs", "genome": [2.0] * 74}, "in [0, 1]"),
    ({"type": "gfs", "genome": [0.5] * 74, "universes": {"speed": 1}}, "unknown universe"),
])
def test_bad_controller_files(tmp_path, bad, msg) -> None:
    from testbed.errors import ControllerFileError

    path = tmp_path / "c.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(ControllerFileError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        load_controller(str(path))


def test_expert_controller_stops_inside_tolerance(write_scenario, flat_doc) -> None:
    """In MuJoCo on flat ground the team comes to rest within the 0.2 m tolerance."""
    flat_doc["limits"]["max_time_s"] = 90
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, GFSController(expert_genome()), "mujoco")
    m = episode_metrics(result, world)
    assert m.success, m.reason
    assert max(m.final_error_m) <= 0.2
    assert m.final_speed_mps < 0.3
    assert math.isfinite(m.energy_j)
