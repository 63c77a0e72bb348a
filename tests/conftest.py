"""Shared fixtures: small scenario files written on the fly, and the shipped controllers'
episodes on the paper's scenarios, run once (helpers: tests/_support.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from testbed._repo import models_dir
from testbed.control.files import GUIDED_FILE, load_controller, reactive_controller_path
from testbed.episodes.result import EpisodeResult
from testbed.episodes.runner import run_episode, run_episodes
from testbed.scenario.dump import to_toml
from testbed.scenario.load import load_scenario
from testbed.sim.world import World, build_world

from _support import PAPER_SCENARIOS, SCENARIO_DIR, flat, unmapped


@pytest.fixture
def flat_doc() -> dict[str, Any]:
    """A deep copy of the flat 30 m test scenario, to edit."""
    return flat()


@pytest.fixture
def write_scenario(tmp_path: Path):
    """Write a scenario document to a TOML file and return its path."""
    counter = {"n": 0}

    def write(doc: dict[str, Any], name: str | None = None) -> Path:
        counter["n"] += 1
        path = tmp_path / (name or f"scenario{counter['n']}.toml")
        path.write_text(to_toml(doc), encoding="utf-8")
        return path

    return write


@pytest.fixture
def hidden_rock_file(write_scenario) -> Path:  # noqa: ANN001
    """The flat 30 m map with a mesa on the team's straight way that its prior lacks, and an
    8 m sensing range (a scenario file)."""
    return write_scenario(unmapped({"shape": "disc", "center": [15.0, 15.5], "radius": 0.6,
                                    "height_m": 0.6}))


@pytest.fixture
def gap_world(write_scenario, flat_doc: dict[str, Any], tmp_path: Path):  # noqa: ANN001
    """A world of the flat map with a wall between start and target and a gap off the
    straight line (y = 20..29 m), for targets given as four points, and its plan that keeps
    0.5 m beyond the 1 m threshold where it can: ``make(target) -> (world, plan)``."""
    import numpy as np

    from testbed.planning.lattice import LatticePlanner

    def make(target: list[list[float]]) -> tuple[World, Any]:
        trav = np.zeros((61, 61))
        trav[:, 29:32] = 3.0
        trav[40:58, 29:32] = 0.0  # the gap
        np.save(tmp_path / "wall.npy", trav)
        flat_doc["terrain"] = {"source": "file", "path": "wall.npy", "resolution_m": 0.5}
        flat_doc["team"] = {"initial": [[4, 9], [6, 9], [6, 7], [4, 7]], "target": target}
        flat_doc["limits"]["max_time_s"] = 120
        world = build_world(load_scenario(write_scenario(flat_doc)))
        plan = LatticePlanner(world.tmap, world.layout.offsets, 1.0, spacing_m=1.0,
                              headings=16, soft_m=0.5).plan(world.layout.start,
                                                            world.layout.goal)
        assert plan is not None
        return world, plan

    return make


@pytest.fixture(scope="session")
def paper_worlds() -> dict[str, World]:
    """The paper's five scenarios, built once."""
    return {name: build_world(load_scenario(SCENARIO_DIR / f"{name}.toml"))
            for name in PAPER_SCENARIOS}


@pytest.fixture(scope="session")
def reactive_paper_episodes(paper_worlds: dict[str, World]) -> dict[str, EpisodeResult]:
    """The shipped reactive controller's MuJoCo episode on each paper scenario, run once for
    the golden and the behavioural regression."""
    path = reactive_controller_path()
    assert path is not None, "models/controller.json is missing"
    controller, _ = load_controller(str(path))
    return {name: run_episode(w, controller, "mujoco") for name, w in paper_worlds.items()}


@pytest.fixture(scope="session")
def guided_paper_episodes(paper_worlds: dict[str, World]) -> dict[str, EpisodeResult]:
    """The shipped guided controller's MuJoCo episodes on the paper scenarios, one lockstep
    batch run once (it plans each map: about 15 s in all)."""
    controller, _ = load_controller(str(models_dir() / GUIDED_FILE))
    results = run_episodes(list(paper_worlds.values()), controller, "mujoco")
    return dict(zip(paper_worlds, results, strict=True))
