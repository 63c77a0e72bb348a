"""Regression on golden episodes: the controller shipped in models/ on the paper's scenarios.

The tolerances come from each scenario's measured spread (testbed.regression), so the goldens
hold on any x86-64 machine with the locked versions, and still fail on a real change. With
other versions installed, only the version test fails (naming each package): the golden
comparisons are skipped, and test_behaviour.py holds the same episodes to their end reason,
verdict and path ratio under any version.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import testbed.control.sensing
import testbed.episodes.metrics
from testbed._repo import (
    RESULT_PACKAGES,
    file_sha256,
    numpy_avx512,
    package_versions,
    version_differences,
)
from testbed.control.files import load_controller, reactive_controller_path
from testbed.control.gfs import GFSController
from testbed.episodes.runner import run_episode
from testbed.results.regression import (
    compare_early,
    compare_final,
    early_record,
    early_run,
    load_goldens,
    record,
    with_version_note,
)
from testbed.scenario.load import load_scenario
from testbed.sim.world import World, build_world
from testbed.training.fitness import Penalties

from _support import PAPER_SCENARIOS, REPO, SCENARIO_DIR

GOLDEN = REPO / "tests" / "golden" / "episodes.json"
_VERSION_TEST = "test_the_installed_versions_are_the_locked_ones"
# the goldens' tolerances hold only with the versions they were made with
_VERSIONS_DIFFER = version_differences(load_goldens(GOLDEN).get("versions", {}))
needs_golden_versions = pytest.mark.skipif(
    bool(_VERSIONS_DIFFER), reason=f"installed versions are not the goldens' (see {_VERSION_TEST}"
    f": {'; '.join(_VERSIONS_DIFFER)}); test_behaviour.py still checks the behaviour")


@pytest.fixture(scope="module")
def shipped():
    path = reactive_controller_path()
    assert path is not None, "models/controller.json is missing"
    return path, load_controller(str(path))[0]


@pytest.fixture(scope="module")
def goldens():
    return load_goldens(GOLDEN)


@pytest.fixture(scope="module")
def worlds(paper_worlds):
    return paper_worlds


def test_goldens_belong_to_the_shipped_controller(shipped, goldens) -> None:
    assert goldens["controller_sha256"] == file_sha256(shipped[0]), (
        "models/controller.json changed: run scripts/update_goldens.py")
    assert set(goldens["scenarios"]) == set(PAPER_SCENARIOS)


def _locked_versions() -> dict[str, str]:
    pins = {}
    for line in (REPO / "requirements.lock").read_text().splitlines():
        name, sep, version = line.partition("==")
        if sep and not line.startswith((" ", "#")):
            pins[name.strip().lower()] = version.split()[0].rstrip("\\").strip()
    return pins


def test_goldens_and_controller_were_made_with_the_locked_versions(shipped, goldens) -> None:
    """The lock, the goldens and models/controller.json name the same versions of every
    package that decides a result (scripts/upgrade.py moves all three together)."""
    pins = _locked_versions()
    controller_versions = json.loads(shipped[0].read_text())["versions"]
    for name in RESULT_PACKAGES:
        assert goldens["versions"][name] == pins[name], name
        assert controller_versions[name] == pins[name], name


def test_the_installed_versions_are_the_locked_ones() -> None:
    """`bash scripts/setup.sh` installs exactly the lock (a fresh machine gets these); other
    versions get one failure, this one, that names them and says what to do (the golden
    comparisons are skipped; the behavioural regression runs)."""
    differences = version_differences(_locked_versions())
    assert not differences, (
        "the shipped controller, the goldens and BENCHMARKS.md belong to the versions in "
        "requirements.lock, but " + "; ".join(d.replace(" recorded", " locked")
                                            for d in differences)
        + ". The golden-episode comparisons are skipped with these versions; the behavioural "
        "regression (tests/results/test_behaviour.py: end reasons, verdicts, path ratios), "
        "which holds under any versions, still ran in a full test run. Install the locked "
        "versions (bash scripts/setup.sh), or move the lock, the "
        "goldens and the controller to these versions with python scripts/upgrade.py")


def test_the_shipped_controller_was_trained_on_the_shipped_scenarios(shipped) -> None:
    """Its training record names files of this repository whose contents are unchanged (edit a
    training scenario and this fails: the controller must be retrained)."""
    training = json.loads(shipped[0].read_text())["training"]
    assert training["scenarios"] == ["train-1", "train-2"]
    assert training["scenario_files"] == ["scenarios/train-1.toml", "scenarios/train-2.toml"]
    for name, digest in zip(training["scenario_files"], training["scenario_sha256"], strict=True):
        assert file_sha256(REPO / name) == digest, f"{name} changed since the training"


def test_the_shipped_controller_was_trained_with_the_default_penalties(shipped) -> None:
    """Change a default of `Penalties` and this fails: the controller must be retrained."""
    training = json.loads(shipped[0].read_text())["training"]
    assert Penalties.recorded(training["penalties"]) == Penalties()


@pytest.fixture(scope="module")
def records(worlds, reactive_paper_episodes):
    return {name: record(reactive_paper_episodes[name], w) for name, w in worlds.items()}


@needs_golden_versions
@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_early_states(name: str, records, goldens) -> None:
    """The robots' positions at 2 s and 5 s and the metrics of the first 5 s, to within ten
    times their spread under 1e-9 start perturbations."""
    problems = compare_early(records[name]["early"], goldens["scenarios"][name], name)
    assert with_version_note(problems, goldens) == []


@needs_golden_versions
@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_final_states(name: str, records, goldens) -> None:
    """The end reason, time, final positions (trapped: the region) and whole-episode metrics,
    to within three times their spread."""
    problems = compare_final(records[name]["final"], goldens["scenarios"][name], name)
    assert with_version_note(problems, goldens) == []


# Scenarios the shipped reactive controller is known to fail (strict xfail: a fix shows up).
# None since the test map was redrawn: on the map before it, the controller collided at a
# 4.3 m gap on test-2 (20.7 s), in all 48 perturbed runs.
_KNOWN_FAILURES: dict[str, str] = {}


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=_KNOWN_FAILURES[n]))
    if n in _KNOWN_FAILURES else n for n in PAPER_SCENARIOS])
def test_reaches_the_target(name: str, records) -> None:
    final = records[name]["final"]
    assert final["reason"] == "success"
    assert max(final["final_error_m"]) <= final["target_tolerance_m"]


def _early(world: World, controller) -> dict:
    return early_record(early_run(world, controller), world)


def _flagged(worlds: dict[str, World], controller, goldens: dict) -> list[str]:
    return [p for name, w in worlds.items()
            for p in compare_early(_early(w, controller), goldens["scenarios"][name], name)]


def _with_robot(world: World, **changes: float) -> World:
    sc = world.scenario
    scenario = dataclasses.replace(sc, robot=dataclasses.replace(sc.robot, **changes))
    return World(scenario, world.elevation, world.tmap, world.layout)


def _planar_and_vertical(robot_pos: np.ndarray) -> np.ndarray:
    """A plausible bug: 3-D instead of planar path length."""
    if robot_pos.shape[0] < 2:
        return np.zeros(robot_pos.shape[1])
    return np.linalg.norm(np.diff(robot_pos, axis=0), axis=-1).sum(axis=0)


@needs_golden_versions
def test_the_regression_catches_real_changes(shipped, worlds, goldens, monkeypatch) -> None:
    """The unchanged controller passes the early checks; a changed gene, physics parameter,
    sensing rule or metric fails them (each on some scenario)."""
    ctrl = shipped[1]
    assert _flagged(worlds, ctrl, goldens) == []
    genome = ctrl.genomes[0]
    for gene in (6, 8, 40):  # FIS1 mid speed peak, mid turn peak; a FIS2 rule's weight
        g = genome.copy()
        g[gene] = g[gene] - 0.01 if g[gene] > 0.5 else g[gene] + 0.01
        assert _flagged(worlds, GFSController(g, ctrl.universes), goldens), f"gene {gene}"
    stiffer = {n: _with_robot(w, kv=w.scenario.robot.kv * 1.01) for n, w in worlds.items()}
    assert _flagged(stiffer, ctrl, goldens), "kv 1% higher"
    heavier = {n: _with_robot(w, mass_kg=w.scenario.robot.mass_kg * 1.01)
               for n, w in worlds.items()}
    assert _flagged(heavier, ctrl, goldens), "robots 1% heavier"
    counter_clockwise = testbed.control.sensing.relative_angle
    with monkeypatch.context() as m:  # angles measured clockwise
        m.setattr(testbed.control.sensing, "relative_angle", lambda h, v: -counter_clockwise(h, v))
        assert _flagged(worlds, ctrl, goldens), "clockwise angles"
    with monkeypatch.context() as m:
        m.setattr(testbed.episodes.metrics, "path_lengths", _planar_and_vertical)
        assert _flagged(worlds, ctrl, goldens), "3-D path length"


def _history_digest(name: str, controller) -> str:
    world = build_world(load_scenario(SCENARIO_DIR / f"{name}.toml"))
    r = run_episode(world, controller, "mujoco")
    h = hashlib.sha256()
    for a in (r.t, r.robot_pos, r.commands, r.box_pos, r.box_quat, r.obstacle_distance,
              r.energy_j):
        h.update(np.ascontiguousarray(a).tobytes())
    return f"{r.reason} {h.hexdigest()}"


_DIGEST_SCRIPT = """
import sys
sys.path[:0] = [{tests!r}, {here!r}]
from test_regression import _history_digest
from testbed.control.files import load_controller, reactive_controller_path
print(_history_digest({name!r}, load_controller(str(reactive_controller_path()))[0]))
"""


def test_two_runs_on_one_machine_agree_bit_for_bit(shipped) -> None:
    """The same episode twice in this process, and once in a fresh one: the same bits."""
    first = _history_digest("test-1", shipped[1])
    assert _history_digest("test-1", shipped[1]) == first
    code = _DIGEST_SCRIPT.format(tests=str(REPO / "tests"), here=str(REPO / "tests" / "results"),
                                 name="test-1")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == first


@needs_golden_versions
@pytest.mark.skipif(not numpy_avx512(), reason="this CPU has no AVX-512 to switch off")
def test_the_goldens_hold_without_avx512() -> None:
    """NumPy's AVX-512 kernels switched off, as on a machine without them (an AMD EPYC of
    the Zen 2/3 kind): other last bits, other trajectories, the same verdict."""
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": "X86_V4"}
    proc = subprocess.run([sys.executable, str(REPO / "scripts" / "update_goldens.py"),
                           "--check"], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "all within tolerance" in proc.stdout


def test_a_version_difference_is_named_in_the_failure() -> None:
    goldens = {"versions": {**package_versions(), "mujoco": "0.0.1"}}
    assert with_version_note([], goldens) == []  # nothing failed: nothing to explain
    out = with_version_note(["test-1: a robot ends 1 m from the golden position"], goldens)
    assert len(out) == 2
    assert "mujoco" in out[-1] and "0.0.1 recorded" in out[-1]
    assert "scripts/setup.sh" in out[-1] and "scripts/upgrade.py" in out[-1]
    assert version_differences(package_versions()) == []


def test_under_other_versions_the_goldens_give_one_failure_and_skip(tmp_path) -> None:
    """With MuJoCo reported as another version (a plugin that patches what the package
    reads), the version test is the one failure, naming it, and every golden comparison
    skips, pointing at it."""
    (tmp_path / "other_versions.py").write_text(
        "import testbed._repo as repo\n"
        "_real = repo.package_versions\n"
        "def _other():\n"
        "    versions = _real()\n"
        "    versions['mujoco'] = '9.9.9'\n"
        "    return versions\n"
        "repo.package_versions = _other\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "other_versions", "-p", "no:cacheprovider",
         "-rs", str(REPO / "tests" / "results" / "test_regression.py"), "-k",
         "installed_versions or early_states or final_states or catches_real"],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    out = proc.stdout
    assert "1 failed" in out and "11 skipped" in out, out[-3000:]
    assert "mujoco 9.9.9 installed" in out and "see test_the_installed_versions" in out
