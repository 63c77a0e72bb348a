"""The orbital benchmark world: rocks off the prior map, a sensing range, two planner rows."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from testbed.errors import RunError, ScenarioError
from testbed.results.benchmark import (
    PLANNER,
    PLANNER_PRIOR,
    SETTINGS,
    BenchmarkSettings,
    _check_settings,
    read_rows,
    run_benchmark,
)
from testbed.results.yardstick import WAY_RUNGS_M, plan_for, way_slack
from testbed.scenario.generate import (
    ORBITAL_DETECT_M,
    generate,
    map_spec,
    orbital_doc,
    orbital_world,
    rock_seed,
)
from testbed.terrain.rocks import add_rocks
from testbed.training.executors import SerialExecutor

ORBITAL = BenchmarkSettings(maps=2, seed=7, controllers=(("apf", "apf"),), physics="kinematic",
                            chunk=2, map_size_m=30.0, headings=16, world="orbital")


@pytest.fixture(scope="module")
def orbital_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("orbital")
    run_benchmark(ORBITAL, out, SerialExecutor())
    return out


def test_an_orbital_world_is_the_generated_map_with_rocks_and_a_range() -> None:
    g = generate(7, map_spec(7, 30.0))
    doc = orbital_doc(g.doc, g.seed, 0.1, 12.0)
    assert doc["terrain"]["rocks"] == {"abundance": 0.1, "seed": rock_seed(7),
                                       "detect_m": ORBITAL_DETECT_M}
    assert doc["sensing"] == {"range_m": 12.0} and "rocks" not in g.doc["terrain"]
    assert rock_seed(7) == rock_seed(7) != rock_seed(8)
    world = orbital_world(g, 0.1, 12.0)
    assert world.sensing_range_m == 12.0 and world.scenario.name == g.world.scenario.name
    assert len(world.rocks) > 10
    seen = world.rocks.diameter >= ORBITAL_DETECT_M
    np.testing.assert_array_equal(world.unmapped_rocks.diameter, world.rocks.diameter[~seen])
    e = g.world.elevation
    np.testing.assert_array_equal(world.elevation.elevation,
                                  add_rocks(e.elevation, e.dx, e.dy, world.rocks))
    np.testing.assert_array_equal(world.prior_elevation.elevation,
                                  add_rocks(e.elevation, e.dx, e.dy, world.rocks, seen))
    assert world.tmap.obstacles.sum() > world.prior_tmap.obstacles.sum()
    bare = orbital_world(g, 0.0)  # no rocks: the prior is the truth, the generated terrain
    assert bare.prior_tmap is bare.tmap and len(bare.rocks) == 0
    np.testing.assert_array_equal(bare.elevation.elevation, e.elevation)
    with pytest.raises(ScenarioError, match="abundance"):
        orbital_world(g, 1.5)


def test_orbital_rows_have_the_prior_planner_and_the_oracle(orbital_run: Path) -> None:
    doc = json.loads((orbital_run / "benchmark.json").read_text())
    assert set(doc["controllers"]) == {"apf", PLANNER_PRIOR, PLANNER}
    assert set(doc["common"]) == {"maps", "apf", PLANNER_PRIOR, PLANNER}
    assert doc["world"] == {"kind": "orbital", "rock_abundance": 0.07, "detect_m": 1.5,
                            "sensing_range_m": 10.0}
    assert doc["settings"]["world"] == "orbital"
    saved = json.loads((orbital_run / SETTINGS).read_text())
    assert (saved["world"], saved["rock_abundance"], saved["sensing_range_m"]) == (
        "orbital", 0.07, 10.0)
    text = (orbital_run / "summary.md").read_text()
    assert "orbital world: rocks k = 0.07, those under 1.5 m unmapped, sensing 10 m" in text
    assert "| planner-prior |" in text and "| planner |" in text
    assert ("on maps with a plan [95% CI] | halted, maps without | with a plan: tight, roomy |"
            in text)
    assert doc["controllers"][PLANNER]["planned"]["n"] == 2  # both maps have a plan
    oracle = doc["controllers"][PLANNER]
    assert oracle["tight"]["n"] + oracle["roomy"]["n"] == 2
    assert oracle["tight"]["successes"] + oracle["roomy"]["successes"] == oracle["successes"]
    assert doc["controllers"]["apf"]["unplanned"] == {"n": 0, "halted": 0}
    rows = read_rows(orbital_run)
    maps = {r["map"]: r for r in rows if r["controller"] == "map"}
    assert set(maps) == {"gen-7", "gen-8"}
    for name, m in maps.items():
        world = orbital_world(generate(7 if name == "gen-7" else 8, map_spec(
            7 if name == "gen-7" else 8, 30.0)))
        assert m["rocks"] == len(world.rocks) > 0
        assert m["unmapped_rocks"] == len(world.unmapped_rocks)
        assert m["obstacle_share"] > m["prior_obstacle_share"] > 0  # the rocks' footprints
        assert m["plan_found"] and m["prior_plan_found"] and m["plan_spacing_m"] == 1.0
        assert m["plan_slack_m"] == pytest.approx(
            m["plan_min_clearance_m"] - world.scenario.limits.collision_threshold_m)
        assert m["plan_length_m"] == pytest.approx(plan_for(world, headings=16).length_m)
        assert m["way_slack_m"] == way_slack(world, m["plan_spacing_m"], 1.0, 16)
        assert m["way_slack_m"] in (0.0, *WAY_RUNGS_M)
        assert m["prior_plan_length_m"] == pytest.approx(
            plan_for(world, headings=16, prior=True).length_m)
    planner = doc["controllers"][PLANNER]
    assert planner["success_rate"] == 1.0 and 0.97 < planner["ratio_to_planner_median"] < 1.05
    blind = [r for r in rows if r["controller"] == PLANNER_PRIOR]
    assert len(blind) == 2 and all(r["collided"] for r in blind)  # it drives into the rocks


def test_without_rocks_the_prior_planner_is_the_planner(tmp_path: Path) -> None:
    """Abundance 0: the prior is the truth, so planner-prior tracks the oracle's own plan and
    its path ratio (to the oracle's plan, as every row's) is the planner's."""
    settings = BenchmarkSettings(**{**ORBITAL.__dict__, "maps": 1, "rock_abundance": 0.0,
                                    "controllers": ()})
    run_benchmark(settings, tmp_path, SerialExecutor())
    rows = {r["controller"]: r for r in read_rows(tmp_path)}
    assert rows["map"]["rocks"] == 0 and rows["map"]["prior_plan_length_m"] == pytest.approx(
        rows["map"]["plan_length_m"])
    same = [{k: v for k, v in rows[n].items() if k not in ("controller", "wall_s")}
            for n in (PLANNER, PLANNER_PRIOR)]
    assert same[0] == same[1] and same[0]["success"]
    assert same[0]["ratio_to_planner"] == pytest.approx(same[0]["path_length_m"]
                                                        / rows["map"]["plan_length_m"])


def test_a_resume_with_another_world_is_refused(orbital_run: Path) -> None:
    known = BenchmarkSettings(**{**ORBITAL.__dict__, "world": "known"})
    with pytest.raises(RunError, match="other settings.*world"):
        run_benchmark(known, orbital_run, SerialExecutor())
    denser = BenchmarkSettings(**{**ORBITAL.__dict__, "rock_abundance": 0.19})
    with pytest.raises(RunError, match="other settings.*rock_abundance"):
        run_benchmark(denser, orbital_run, SerialExecutor())
    nearer = BenchmarkSettings(**{**ORBITAL.__dict__, "sensing_range_m": 5.0})
    with pytest.raises(RunError, match="other settings.*sensing_range_m"):
        run_benchmark(nearer, orbital_run, SerialExecutor())


def test_settings_from_before_worlds_resume_as_the_known_world(tmp_path: Path) -> None:
    known = BenchmarkSettings(maps=1, seed=7, physics="kinematic", map_size_m=30.0)
    old = {k: v for k, v in known.to_dict().items()
           if k not in ("world", "rock_abundance", "sensing_range_m")}
    (tmp_path / SETTINGS).write_text(json.dumps(old))
    _check_settings(tmp_path, known)  # resumes
    assert known.world == "known" and known.planner_rows() == [PLANNER]
    with pytest.raises(RunError, match="world"):
        _check_settings(tmp_path, BenchmarkSettings(**{**known.__dict__, "world": "orbital"}))
    with pytest.raises(RunError, match="mars"):
        BenchmarkSettings(world="mars")
