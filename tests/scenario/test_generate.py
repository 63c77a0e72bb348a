"""Generated scenarios: seeded, solvable, non-trivial, written as files that load back the same."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.generate import main as generate_main
from testbed.scenario.dump import to_toml
from testbed.scenario.generate import generate, write_scenarios
from testbed.scenario.load import load_scenario
from testbed.scenario.reachability import check_scenario_map
from testbed.scenario.spec import GeneratorSpec
from testbed.sim.world import build_world

# relief is peak to peak over the map: a smaller map needs less for the same slopes
SMALL = GeneratorSpec(size_m=40.0, relief_m=0.6, min_distance_m=20.0, margin_m=5.0,
                      max_time_s=60.0)


def test_same_seed_same_scenario_and_seeds_differ() -> None:
    a, b, c = generate(3, SMALL), generate(3, SMALL), generate(4, SMALL)
    assert np.array_equal(a.world.elevation.elevation, b.world.elevation.elevation)
    assert np.array_equal(a.world.scenario.team.initial, b.world.scenario.team.initial)
    assert not np.array_equal(a.world.scenario.team.initial, c.world.scenario.team.initial)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_generated_scenarios_are_solvable_and_non_trivial(seed: int) -> None:
    g = generate(seed, SMALL)
    sc = g.world.scenario
    chk = check_scenario_map(g.world)
    assert chk == g.check
    assert chk.corridor_exists and math.isfinite(chk.shortest_ratio)
    assert min(chk.start_clearance_m, chk.goal_clearance_m) >= SMALL.clearance_m
    assert chk.straight_line_blocked(sc.limits.collision_threshold_m)
    centres = sc.team.initial.mean(axis=0), sc.team.target.mean(axis=0)
    assert np.linalg.norm(centres[1] - centres[0]) >= SMALL.min_distance_m
    for c in centres:
        assert (c >= SMALL.margin_m - 1e-9).all() and (c <= 40.0 - SMALL.margin_m + 1e-9).all()


def test_generated_scenario_files_load_back_to_the_same_world(tmp_path) -> None:
    paths = write_scenarios(3, 2, tmp_path, SMALL)
    assert [p.name for p in paths] == ["gen-3.toml", "gen-4.toml"]
    for seed, path in zip((3, 4), paths, strict=True):
        g = generate(seed, SMALL)
        world = build_world(load_scenario(path))
        assert np.array_equal(world.elevation.elevation, g.world.elevation.elevation)
        assert np.array_equal(world.tmap.traversable, g.world.tmap.traversable)
        assert np.array_equal(world.scenario.team.initial, g.world.scenario.team.initial)
        assert np.array_equal(world.scenario.team.target, g.world.scenario.team.target)
        assert world.scenario.limits == g.world.scenario.limits
    again = write_scenarios(3, 1, tmp_path / "again", SMALL)[0]
    assert again.read_text() == paths[0].read_text()


def test_generate_cli_writes_files_and_refuses_bad_input(tmp_path, capsys) -> None:
    assert generate_main(["--seed", "7", "--out", str(tmp_path / "gen")]) == 0
    assert load_scenario(tmp_path / "gen" / "gen-7.toml").name == "gen-7"
    (tmp_path / "file").write_text("x")
    for argv in (["--count", "0", "--out", str(tmp_path)],
                 ["--seed", "-1", "--out", str(tmp_path)],
                 ["--out", str(tmp_path / "file")],
                 ["--hurst", "1", "--out", str(tmp_path)],
                 ["--relief-m", "nan", "--out", str(tmp_path)],
                 ["--clearance-m", "-1", "--out", str(tmp_path)],
                 ["--size-m", "40", "--out", str(tmp_path)],  # min distance 60 m cannot fit
                 ["--max-tries", "0", "--out", str(tmp_path)],
                 ["--resolution-m", "30", "--size-m", "40", "--margin-m", "5",
                  "--min-distance-m", "20", "--max-tries", "2", "--out", str(tmp_path)]):
        capsys.readouterr()
        with pytest.raises(SystemExit) as exc:
            raise SystemExit(generate_main(argv))
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "Traceback" not in err, argv


def test_generator_options_reach_the_scenarios(tmp_path) -> None:
    """The CLIs' --<field> options give the same scenarios as that GeneratorSpec."""
    argv = ["--size-m", "40", "--relief-m", "0.6", "--min-distance-m", "20", "--margin-m", "5",
            "--max-time-s", "60", "--seed", "3", "--count", "2", "--out", str(tmp_path)]
    assert generate_main(argv) == 0
    assert [p.name for p in sorted(tmp_path.glob("*.toml"))] == ["gen-3.toml", "gen-4.toml"]
    assert (tmp_path / "gen-3.toml").read_text() == to_toml(generate(3, SMALL).doc)
    assert load_scenario(tmp_path / "gen-4.toml").limits.max_time_s == 60.0


def test_unblocked_scenarios_may_have_a_clear_straight_path() -> None:
    spec = GeneratorSpec(**{**SMALL.__dict__, "blocked": False})
    clear = [s for s in range(20)
             if not generate(s, spec).check.straight_line_blocked(1.0)]
    assert clear  # with relief this low, some draws leave the straight line clear


def test_bad_generator_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="min_distance_m"):
        GeneratorSpec(size_m=40.0, margin_m=5.0, min_distance_m=60.0)
    with pytest.raises(ValueError):
        GeneratorSpec(max_tries=0)
    for bad in ({"hurst": 0.0}, {"relief_m": -1.0}, {"cutoff_m": float("inf")},
                {"clearance_m": -0.5}, {"size_m": float("nan")}):
        with pytest.raises(ValueError):
            GeneratorSpec(**bad)


def test_every_generator_field_has_an_option() -> None:
    import argparse
    from dataclasses import fields

    from testbed._cli import add_generator_options

    p = argparse.ArgumentParser()
    add_generator_options(p)
    dests = {a.dest.removeprefix("gen_") for a in p._actions if a.dest.startswith("gen_")}
    assert dests == {f.name for f in fields(GeneratorSpec)} - {
        "blocked", "object_size_m", "attach", "object_vertices"} | {"unblocked", "team"}
