"""The benchmark: maps, the planner yardstick, every controller, files, resume, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from testbed import benchmark as benchmark_cli
from testbed.errors import RunError
from testbed.results.benchmark import (
    BenchmarkSettings,
    read_rows,
    run_benchmark,
)
from testbed.results.benchmark_tables import (
    TIGHT_SLACK_M,
    common_ratios,
    controller_stats,
    stats,
    summary,
    tight_maps,
    wilson,
)
from testbed.results.yardstick import WAY_RUNGS_M, plan_for
from testbed.training.executors import SerialExecutor

from _support import one_line

SMALL = BenchmarkSettings(maps=3, seed=7, controllers=(("apf", "apf"),), physics="kinematic",
                          chunk=2, map_size_m=30.0, headings=16)
KEYS = {"n", "success_rate", "collision_rate", "timeout_rate", "tilt_violation_rate",
        "ratio_to_planner_median", "ratio_to_planner_p90", "energy_j_median", "wall_s"}


@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bench")
    run_benchmark(SMALL, out, SerialExecutor())
    return out


def test_the_benchmark_writes_every_controller_against_the_planner(small_run: Path) -> None:
    doc = json.loads((small_run / "benchmark.json").read_text())
    assert set(doc["controllers"]) == {"apf", "planner"}
    for figures in doc["controllers"].values():
        assert KEYS <= set(figures) and figures["n"] == 3
    assert doc["maps"] == 3 and doc["plans_found"] == 3
    planner = doc["controllers"]["planner"]
    assert planner["success_rate"] == 1.0  # on open 30 m maps the robots track their plan
    # tracking a plan costs about the plan's path (a lag rounds corners)
    assert 0.97 < planner["ratio_to_planner_median"] < 1.05
    rows = read_rows(small_run)
    assert all("way_slack_m" not in r for r in rows)  # the known world's maps are not split
    assert all("tight" not in figures for figures in doc["controllers"].values())
    apf = [r for r in rows if r["controller"] == "apf"]
    for r in apf:
        if r["success"]:
            plan = next(m for m in rows if m["controller"] == "map" and m["map"] == r["map"])
            assert r["ratio_to_planner"] == pytest.approx(r["path_length_m"]
                                                          / plan["plan_length_m"])
    text = (small_run / "summary.md").read_text()
    assert "| planner |" in text and "| apf |" in text and "[" in text  # Wilson intervals
    for plot in ("ratios.png", "failures.png"):
        assert (small_run / plot).stat().st_size > 5_000


def test_a_rerun_resumes_and_an_interrupted_one_completes(small_run: Path, tmp_path: Path
                                                          ) -> None:
    before = read_rows(small_run)
    run_benchmark(SMALL, small_run, SerialExecutor())  # all done: nothing new
    assert read_rows(small_run) == before
    out = tmp_path / "cut"
    out.mkdir()
    (out / "settings.json").write_text((small_run / "settings.json").read_text())
    first = [r for r in before if r.get("item", "").startswith("seed:7")
             or (r["controller"] != "map" and r["map"] == "gen-7")]
    (out / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in first) + '{"cut')
    run_benchmark(SMALL, out, SerialExecutor())
    key = [(r["controller"], r["map"]) for r in read_rows(out)]
    assert sorted(key) == sorted((r["controller"], r["map"]) for r in before)
    resumed = json.loads((out / "benchmark.json").read_text())["controllers"]
    whole = json.loads((small_run / "benchmark.json").read_text())["controllers"]
    for name in whole:  # the same numbers (but the wall times)
        assert {k: v for k, v in resumed[name].items() if k != "wall_s"} == {
            k: v for k, v in whole[name].items() if k != "wall_s"}
    with pytest.raises(RunError, match="other settings"):
        run_benchmark(BenchmarkSettings(**{**SMALL.__dict__, "maps": 4}), out,
                      SerialExecutor())


class Backwards(SerialExecutor):
    """Finishes the chunks last first, as a pool may when the first chunk is the longest."""

    def iter_chunks(self, fn, chunks):  # noqa: ANN001, ANN201
        return reversed(list(super().iter_chunks(fn, chunks)))


def test_chunks_that_finish_out_of_order_give_the_same_results(small_run: Path,
                                                                tmp_path: Path) -> None:
    run_benchmark(SMALL, tmp_path, Backwards())
    written = [r["item"] for r in read_rows(tmp_path) if r["controller"] == "map"]
    assert written == ["seed:9", "seed:7", "seed:8"]  # as they finished: chunks (9), (7, 8)
    doc = json.loads((tmp_path / "benchmark.json").read_text())
    whole = json.loads((small_run / "benchmark.json").read_text())
    assert [m["item"] for m in doc["map_rows"]] == ["seed:7", "seed:8", "seed:9"]
    assert doc["map_rows"] == [{**m, "plan_wall_s": d["plan_wall_s"]}
                               for m, d in zip(whole["map_rows"], doc["map_rows"], strict=True)]
    for name in whole["controllers"]:
        assert {k: v for k, v in doc["controllers"][name].items() if k != "wall_s"} == {
            k: v for k, v in whole["controllers"][name].items() if k != "wall_s"}


def _r(controller: str, map_: str, success: bool, ratio: float, energy: float,
       reached: bool | None = None) -> dict:
    return {"controller": controller, "map": map_, "success": success,
            "reached": success if reached is None else reached, "reason": "success",
            "timeout_kind": None, "collided": False, "tilt_violation": reached and not success,
            "ratio_to_planner": ratio if success else float("nan"), "energy_j": energy,
            "wall_s": 1.0}


def test_energy_medians_are_over_successes_and_reached_is_its_own_count() -> None:
    """Two successes (1 and 3 kJ) and failures that burnt 50 and 60 kJ: the median is 2 kJ; an
    episode that reached its targets over the tilt limit counts as reached, not success."""
    rows = [_r("a", "m1", True, 1.0, 1000.0), _r("a", "m2", True, 1.1, 3000.0),
            _r("a", "m3", False, 9.0, 50000.0), _r("a", "m4", False, 9.0, 60000.0, reached=True)]
    s = stats(rows)
    assert s["energy_j_median"] == 2000.0
    assert s["successes"] == 2 and s["reached"] == 3
    assert s["ratio_to_planner_median"] == pytest.approx(1.05)


def test_success_on_maps_with_a_plan_and_halts_on_the_others_are_counted_apart() -> None:
    """Of four maps two have a plan: success 1 of those 2; of the two without, one episode
    halted and one collided; without the maps, no split."""
    rows = [_r("a", "m1", True, 1.0, 1.0), _r("a", "m2", False, 0.0, 1.0),
            {**_r("a", "m3", False, 0.0, 1.0), "reason": "halted"},
            {**_r("a", "m4", False, 0.0, 1.0), "reason": "collision", "collided": True}]
    s = stats(rows, {"m1", "m2"})
    assert s["planned"] == {"n": 2, "successes": 1, "success_ci95": list(wilson(1, 2))}
    assert s["unplanned"] == {"n": 2, "halted": 1}
    assert s["successes"] == 1 and s["ends"]["halted"] == 1
    assert "planned" not in stats(rows)


def _map(name: str, slack: float | None) -> dict:
    return {"controller": "map", "map": name, "plan_found": slack is not None,
            "plan_slack_m": 0.0 if slack is not None else None, "way_slack_m": slack}


def test_tight_maps_are_those_whose_widest_way_keeps_less_than_the_slack() -> None:
    """A map whose widest way keeps just under TIGHT_SLACK_M over the threshold is tight, one
    keeping it exactly is not, whatever its yardstick plan keeps; a map without a plan is
    neither; a planned map row without the field (a run from before it, or on the known
    world) makes no split at all. The cut is one of the rungs way_slack tries."""
    assert TIGHT_SLACK_M in WAY_RUNGS_M
    maps = [_map("m1", 0.0), _map("m2", TIGHT_SLACK_M - 1e-9), _map("m3", TIGHT_SLACK_M),
            _map("m4", 0.2), _map("m5", None)]
    assert tight_maps(maps) == {"m1", "m2"}
    old = {k: v for k, v in _map("m6", 0.0).items() if k != "way_slack_m"}
    assert tight_maps([*maps, old]) is None
    assert tight_maps([_map("m5", None), {**old, "plan_found": False}]) == set()


def test_success_on_tight_and_roomy_ways_is_counted_apart() -> None:
    """Of four maps with a plan two are tight (one success) and two roomy (both succeed); the
    map without a plan counts in neither; summary.md gives the split, "-" for a run without
    it."""
    maps = [_map("m1", 0.0), _map("m2", 0.0), _map("m3", 0.05), _map("m4", 0.2),
            _map("m5", None)]
    rows = [_r("a", "m1", True, 1.0, 1.0), _r("a", "m2", False, 0.0, 1.0),
            _r("a", "m3", True, 1.0, 1.0), _r("a", "m4", True, 1.0, 1.0),
            {**_r("a", "m5", False, 0.0, 1.0), "reason": "halted"},
            _r("b", "m1", True, 1.0, 1.0)]
    s = controller_stats(rows, ["a"], maps)["a"]
    assert s["tight"] == {"n": 2, "successes": 1} and s["roomy"] == {"n": 2, "successes": 2}
    assert s["planned"]["successes"] == 3 and s["unplanned"] == {"n": 1, "halted": 1}
    assert "tight" not in stats(rows[:5], {"m1", "m2", "m3", "m4"})
    doc = {"maps": 5, "plans_found": 4, "settings": {"physics": "kinematic"},
           "common": {"maps": 0, "a": float("nan")}, "controllers": {"a": s},
           "provenance": {"commit": "c", "cpu": "cpu", "versions": {}}}
    header, _, row = summary(doc).splitlines()[2:5]
    assert "| halted, maps without | with a plan: tight, roomy |" in header
    assert "| 3/4 [" in row and "| 1/1 | 1/2, 2/2 |" in row
    doc["controllers"]["a"] = {k: v for k, v in s.items() if k not in ("tight", "roomy")}
    assert "| 1/1 | - |" in summary(doc).splitlines()[4]


def test_the_yardstick_falls_back_to_a_finer_lattice(write_scenario, flat_doc, monkeypatch
                                                       ) -> None:
    """Where the lattice has no plan, the yardstick is the plan on half its spacing and twice
    its headings, with that spacing; where neither has one, none."""
    import testbed.results.yardstick as bench
    from testbed.scenario.load import load_scenario
    from testbed.sim.world import build_world

    flat_world = build_world(load_scenario(write_scenario(flat_doc)))
    real, asked = bench.plan_for, []

    def coarse_fails(world, spacing_m=1.0, headings=32, prior=False, on_feet=False):  # noqa: ANN001, ANN202
        asked.append((spacing_m, headings))
        return None if spacing_m == 1.0 else real(world, spacing_m, headings, prior, on_feet)

    monkeypatch.setattr(bench, "plan_for", coarse_fails)
    plan, spacing = bench.yardstick(flat_world, 1.0, 16)
    assert plan is not None and spacing == 0.5 and asked == [(1.0, 16), (0.5, 32)]
    monkeypatch.setattr(bench, "plan_for", lambda *a, **k: None)
    assert bench.yardstick(flat_world) == (None, None)


def test_way_slack_tries_the_rungs_up_to_the_first_without_a_way(flat_doc, write_scenario,
                                                                  monkeypatch) -> None:
    """way_slack asks the yardstick's planner for the threshold plus each rung in order, on
    the lattice the yardstick's plan was made on (twice the headings on its finer one), and
    where that has no plan at a rung on the finer lattice, which the later rungs keep; it
    stops at the first rung no lattice has a plan at and gives the last with one: 0.0 where
    the first already has none, None where the yardstick had no plan (and then plans
    nothing)."""
    import testbed.results.yardstick as bench
    from testbed.scenario.load import load_scenario
    from testbed.sim.world import build_world

    world = build_world(load_scenario(write_scenario(flat_doc)))
    asked: list[tuple] = []

    def widest(top, fine=None):  # ways keep at most the threshold plus ``top`` (the finer
        # lattice's plus ``fine``, the same where None)
        def plan(world, spacing_m, headings, clearance_m=None):  # noqa: ANN001, ANN202
            asked.append((spacing_m, headings, round(clearance_m - 1.0, 6)))
            most = top if fine is None or spacing_m == 1.0 else fine
            return object() if clearance_m < 1.0 + most else None
        return plan

    monkeypatch.setattr(bench, "plan_for", widest(0.07))
    assert bench.way_slack(world, 1.0, 1.0, 16) == 0.05
    assert asked == [(1.0, 16, 0.02), (1.0, 16, 0.05), (1.0, 16, 0.1), (0.5, 32, 0.1)]
    asked.clear()
    assert bench.way_slack(world, 0.5, 1.0, 16) == 0.05  # the finer lattice's plan
    assert asked == [(0.5, 32, 0.02), (0.5, 32, 0.05), (0.5, 32, 0.1)]  # nothing finer
    asked.clear()
    monkeypatch.setattr(bench, "plan_for", widest(0.03, fine=0.15))  # the finer one is wider
    assert bench.way_slack(world, 1.0, 1.0, 16) == 0.1
    assert asked == [(1.0, 16, 0.02), (1.0, 16, 0.05), (0.5, 32, 0.05), (0.5, 32, 0.1),
                     (0.5, 32, 0.2)]  # once dropped to the finer lattice, it stays there
    asked.clear()
    monkeypatch.setattr(bench, "plan_for", widest(0.07, fine=0.0))  # the finer one no wider
    assert bench.way_slack(world, 1.0, 1.0, 16) == 0.05
    monkeypatch.setattr(bench, "plan_for", widest(0.01))
    assert bench.way_slack(world, 1.0, 1.0, 16) == 0.0
    monkeypatch.setattr(bench, "plan_for", widest(5.0))
    assert bench.way_slack(world, 1.0, 1.0, 16) == WAY_RUNGS_M[-1]
    asked.clear()
    assert bench.way_slack(world, None, 1.0, 16) is None and asked == []


@pytest.mark.parametrize(("threshold", "slack"), [(1.0, 0.2), (1.12, 0.1), (1.17, 0.05),
                                                  (1.24, 0.0), (1.25, None)])
def test_way_slack_of_a_gap_is_the_rung_below_the_room_it_leaves(
        flat_doc, write_scenario, tmp_path, threshold, slack) -> None:  # noqa: ANN001
    """A wall across the flat map with one gap of 13 cells (6.5 m): the analysis marks the
    wall's 1 m either side as obstacles (its 2-cell patches of 0.5 m), so 4.5 m is free, and
    a team whose robots sit 1 m either side of the gap's centre line passes it keeping
    1.25 m from the obstacles (checked on the clearance field). Its widest way's slack is the
    largest rung under 1.25 m less the threshold; at a 1.25 m threshold there is no way."""
    import numpy as np

    from testbed.results.yardstick import way_slack, yardstick
    from testbed.scenario.load import load_scenario
    from testbed.sim.world import build_world
    from testbed.terrain.clearance import ClearanceField

    height = np.zeros((61, 61))
    height[:, 29:32] = 3.0
    height[20:33, 29:32] = 0.0  # the gap, y 10-16 m, its centre line y = 13 m
    np.save(tmp_path / "wall.npy", height)
    flat_doc["terrain"] = {"source": "file", "path": "wall.npy", "resolution_m": 0.5}
    flat_doc["team"] = {"initial": [[4, 14], [6, 14], [6, 12], [4, 12]],
                        "target": [[24, 14], [26, 14], [26, 12], [24, 12]]}
    flat_doc["limits"]["collision_threshold_m"] = threshold
    world = build_world(load_scenario(write_scenario(flat_doc)))
    x = np.linspace(5.0, 25.0, 401)
    straight = np.stack([np.column_stack([x + dx, np.full_like(x, y)])
                         for dx, y in ((-1, 14), (1, 14), (1, 12), (-1, 12))], axis=1)
    _, clear = ClearanceField([world.tmap]).query(straight.reshape(1, -1, 2))
    assert clear.min() == pytest.approx(1.25)
    plan, spacing = yardstick(world, 1.0, 16)
    assert (plan is None) == (slack is None)
    assert way_slack(world, spacing, 1.0, 16) == slack


def test_common_ratios_take_only_the_maps_every_controller_succeeded_on() -> None:
    rows = [_r("a", "m1", True, 1.00, 1.0), _r("a", "m2", True, 1.20, 1.0),
            _r("a", "m3", True, 1.40, 1.0),
            _r("b", "m1", True, 1.10, 1.0), _r("b", "m2", False, 0.0, 1.0),
            _r("b", "m3", True, 1.30, 1.0)]
    got = common_ratios(rows, ["a", "b"])
    assert got == {"maps": 2, "a": pytest.approx(1.20), "b": pytest.approx(1.20)}
    assert stats([r for r in rows if r["controller"] == "a"])["ratio_to_planner_median"] \
        == pytest.approx(1.20)  # over its own three
    assert common_ratios(rows + [_r("c", "m9", True, 1.0, 1.0)], ["a", "b", "c"])["maps"] == 0


def test_benchmark_json_traces_its_numbers_back(small_run: Path) -> None:
    """The commit, the versions, the CPU and every controller file's SHA-256 are recorded."""
    from testbed._repo import file_sha256, models_dir

    prov = json.loads((small_run / "benchmark.json").read_text())["provenance"]
    assert set(prov) == {"controller_sha256", "commit", "versions", "cpu"}
    assert prov["versions"]["mujoco"] and "vCPU" in prov["cpu"]
    assert prov["cpu"].endswith((", AVX-512", ", no AVX-512"))
    assert prov["controller_sha256"] == {}  # apf has no file
    settings = BenchmarkSettings(**{**SMALL.__dict__, "controllers": (
        ("gfs", str(models_dir() / "controller.json")),)})
    from testbed.results.benchmark import provenance

    assert provenance(settings)["controller_sha256"] == {
        "gfs": file_sha256(models_dir() / "controller.json")}


def test_the_cpu_names_the_numpy_kernels_that_ran() -> None:
    """The CPU record says whether NumPy ran its AVX-512 kernels: as this process does, and
    "no AVX-512" where they are switched off (as on a CPU without them), since the two give
    other last bits and, on some orbital maps, other ends."""
    import os
    import subprocess
    import sys

    from numpy._core._multiarray_umath import __cpu_features__

    from testbed._repo import cpu_model

    has = bool(__cpu_features__.get("AVX512_SKX"))
    assert cpu_model().endswith(", AVX-512" if has else ", no AVX-512")
    if not has:  # nothing to switch off
        return
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": "X86_V4"}
    off = subprocess.run([sys.executable, "-c", "from testbed._repo import cpu_model; "
                          "print(cpu_model())"], capture_output=True, text=True, env=env,
                         check=True).stdout.strip()
    assert off.endswith(", no AVX-512") and off.removesuffix(", no AVX-512") == (
        cpu_model().rsplit(", ", 1)[0])


def test_a_resume_refuses_a_changed_controller_file(tmp_path: Path) -> None:
    from testbed._repo import models_dir

    ctrl = tmp_path / "c.json"
    ctrl.write_bytes((models_dir() / "controller.json").read_bytes())
    settings = BenchmarkSettings(maps=1, seed=7, controllers=(("gfs", str(ctrl)),),
                                 physics="kinematic", map_size_m=30.0, headings=16)
    out = tmp_path / "run"
    out.mkdir()
    run_benchmark(settings, out, SerialExecutor())
    run_benchmark(settings, out, SerialExecutor())  # unchanged: resumes (nothing to do)
    doc = json.loads(ctrl.read_text())
    ctrl.write_text(json.dumps(doc, indent=1))  # the same controller, other bytes
    with pytest.raises(RunError, match="controller file of gfs changed"):
        run_benchmark(settings, out, SerialExecutor())


def test_wilson_interval() -> None:
    low, high = wilson(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4) and high == pytest.approx(0.9433, abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)


@pytest.mark.parametrize(("argv", "fragment"), [
    (["--controller", "nonsense"], "NAME=FILE"),
    (["--controller", "a=missing.json"], "missing.json"),
    (["--controller", "planner=apf"], "must differ"),
    (["--controller", "planner-prior=apf"], "'planner-prior'"),
    (["--world", "mars"], "--world"),
    (["--world", "orbital", "--rock-abundance", "1.5"], "--rock-abundance"),
    (["--world", "orbital", "--rock-abundance", "-0.1"], "--rock-abundance"),
    (["--world", "orbital", "--sensing-range", "0"], "--sensing-range"),
    (["--world", "orbital", "--sensing-range", "0.5"], "collision threshold"),
    (["--rock-abundance", "0.1"], "need --world orbital"),
    (["--controller", "x=guided:apf"], "guided: needs a GFS"),
    (["--maps", "0"], "nothing to run"),
    (["--maps", "-1"], "--maps"),
    (["--fault", "sun-storm"], "unknown fault"),
    (["--fault", "distance-noise=-0.3"], "distance-noise=SIGMA_M"),
    (["--fault", "dead-robot=1"], "takes no value"),
])
def test_bad_benchmark_input_is_one_line(tmp_path: Path, capsys, argv: list[str],  # noqa: ANN001
                                         fragment: str) -> None:
    try:
        code = benchmark_cli.main([*argv, "--out", str(tmp_path / "b")])
    except SystemExit as exc:
        code = exc.code
    one_line(capsys, code, fragment)


def test_a_guided_gfs_plans_each_map_itself(tmp_path: Path) -> None:
    """``guided:FILE`` steers that GFS along each map's own plan (with its margin), and a
    guided controller file runs as it is; ``guided:apf`` is refused."""
    from testbed.control.files import reactive_controller_path

    reactive = str(reactive_controller_path())
    guided_file = tmp_path / "g.json"
    guided_file.write_text(json.dumps({**json.loads(Path(reactive).read_text()),
                                       "guidance": {}}))
    settings = BenchmarkSettings(maps=2, seed=7, controllers=(
        ("prefixed", "guided:" + reactive), ("file", str(guided_file))), physics="kinematic",
        chunk=2, map_size_m=30.0, headings=16)
    run_benchmark(settings, tmp_path, SerialExecutor())
    doc = json.loads((tmp_path / "benchmark.json").read_text())["controllers"]
    assert doc["prefixed"]["n"] == doc["file"]["n"] == 2
    rows = {(r["controller"], r["map"]): r for r in read_rows(tmp_path)}
    for m in ("gen-7", "gen-8"):  # the default guidance either way: the same episodes
        a, b = rows[("prefixed", m)], rows[("file", m)]
        assert {k: v for k, v in a.items() if k not in ("controller", "wall_s")} == {
            k: v for k, v in b.items() if k not in ("controller", "wall_s")}
    bad = BenchmarkSettings(**{**settings.__dict__, "controllers": (("x", "guided:apf"),)})
    out = tmp_path / "bad"
    out.mkdir()
    with pytest.raises(RunError, match="guided: needs a GFS"):
        run_benchmark(bad, out, SerialExecutor())


def test_the_benchmark_command_knows_the_guided_file_name() -> None:
    from testbed.control.files import GUIDED_FILE

    assert benchmark_cli._GUIDED_FILE == GUIDED_FILE


def test_a_fault_runs_on_every_controller_and_is_recorded(small_run: Path, tmp_path: Path
                                                          ) -> None:
    """A dead robot (drawn per map from the seed) slows the planner's own team; the rows,
    benchmark.json and summary.md name the fault; a resume with another fault is refused."""
    from testbed.episodes.faults import fault_draw
    from testbed.scenario.generate import map_spec

    settings = BenchmarkSettings(**{**SMALL.__dict__, "fault": "dead-robot"})
    run_benchmark(settings, tmp_path, SerialExecutor())
    doc = json.loads((tmp_path / "benchmark.json").read_text())
    assert doc["fault"] == "dead-robot" and doc["settings"]["fault"] == "dead-robot"
    assert "fault dead-robot" in (tmp_path / "summary.md").read_text()
    rows = [r for r in read_rows(tmp_path) if r["controller"] != "map"]
    assert {r["controller"] for r in rows} == {"apf", "planner"}
    healthy = {(r["controller"], r["map"]): r for r in read_rows(small_run)}
    slower = 0
    for r in rows:
        assert r["fault"] == "dead-robot" and r["fault_seed"] == SMALL.seed
        limit = map_spec(int(r["map"].removeprefix("gen-")), SMALL.map_size_m).max_time_s
        robot, onset = fault_draw(SMALL.seed, r["map"], 4, limit)
        assert r["robot"] == robot and onset <= r["onset_s"] < onset + 0.1 + 1e-9
        slower += r["time_s"] > healthy[(r["controller"], r["map"])]["time_s"]
    assert slower >= 2
    with pytest.raises(RunError, match="other settings.*fault"):
        run_benchmark(BenchmarkSettings(**{**SMALL.__dict__, "fault": "delay=2"}), tmp_path,
                      SerialExecutor())


def test_generated_maps_take_a_given_team(tmp_path: Path) -> None:
    """--team: the generated maps carry that scenario's team (8 robots on a 4 x 2 m box)."""
    from _support import SCENARIO_DIR

    team = str(SCENARIO_DIR / "eight-robots.toml")
    settings = BenchmarkSettings(**{**SMALL.__dict__, "maps": 1, "team": team})
    run_benchmark(settings, tmp_path, SerialExecutor())
    doc = json.loads((tmp_path / "benchmark.json").read_text())
    assert doc["settings"]["team"] == team and "team of eight-robots.toml" in (
        tmp_path / "summary.md").read_text()
    from testbed.scenario.generate import TeamShape, generate, map_spec
    from testbed.sim.world import load_world

    world = generate(7, map_spec(7, 30.0, TeamShape.of(load_world(team)))).world
    assert world.n_robots == 8 and world.scenario.object.size_m[:2] == (4.0, 2.0)
    rows = [r for r in read_rows(tmp_path) if r["controller"] == "map"]
    assert rows[0]["map"] == world.scenario.name
    assert rows[0]["plan_length_m"] == pytest.approx(plan_for(world, headings=16).length_m)


def test_a_plan_cache_gives_the_same_results_and_plans_once(
        tmp_path: Path, write_scenario, flat_doc, monkeypatch) -> None:  # noqa: ANN001
    """``--plan-cache DIR``: a second run reads its plans from DIR and writes the same rows."""
    import numpy as np

    from testbed.control.files import reactive_controller_path
    from testbed.planning import guide, store
    from testbed.planning.lattice import LatticePlanner

    elev = np.zeros((61, 61))
    elev[:45, 29:32] = 3.0
    np.save(tmp_path / "wall.npy", elev)
    flat_doc["terrain"] = {"source": "file", "path": "wall.npy", "resolution_m": 0.5}
    scenario = write_scenario(flat_doc, "wall.toml")
    monkeypatch.setenv(store.ENV, "")  # main sets it for its workers; restored afterwards
    planned = []
    plan = LatticePlanner.plan
    monkeypatch.setattr(LatticePlanner, "plan", lambda *a: planned.append(1) or plan(*a))
    argv = ["--maps", "0", "--scenario", str(scenario), "--physics", "kinematic",
            "--controller", f"g=guided:{reactive_controller_path()}",
            "--plan-cache", str(tmp_path / "plans")]
    rows = []
    for out in ("a", "b"):
        guide._PLANS.clear()
        assert benchmark_cli.main([*argv, "--out", str(tmp_path / out)]) == 0
        rows.append({r["controller"]: {k: v for k, v in r.items() if not k.endswith("wall_s")}
                     for r in read_rows(tmp_path / out)})
    assert rows[0] == rows[1] and set(rows[0]) == {"g", "planner", "map"}
    assert len(list((tmp_path / "plans").glob("*.npz"))) == 1
    assert len(planned) == 3  # the yardstick (not stored) in each run, the guided plan once


def test_the_benchmarks_energy_is_the_work_evaluate_prints(tmp_path: Path) -> None:
    """In MuJoCo a benchmark row's energy is the actuators' work integrated every physics step:
    the same number, to the last bit, as evaluate's run of that episode (the power sampled once
    a control step reads otherwise: 1.0-2.9 times lower, by controller)."""
    from testbed.control.apf import APFController
    from testbed.episodes.metrics import episode_metrics
    from testbed.episodes.runner import run_episodes
    from testbed.scenario.generate import generate, map_spec

    settings = BenchmarkSettings(maps=1, seed=7, controllers=(("apf", "apf"),),
                                 physics="mujoco", chunk=1, map_size_m=30.0, headings=16)
    run_benchmark(settings, tmp_path, SerialExecutor())
    doc = json.loads((tmp_path / "benchmark.json").read_text())
    assert doc["energy_method"] == "integrated"
    row = next(r for r in read_rows(tmp_path) if r["controller"] == "apf")
    world = generate(7, map_spec(7, 30.0)).world
    energy = {exact: episode_metrics(run_episodes([world], APFController(), "mujoco",
                                                  exact_energy=exact)[0], world).energy_j
              for exact in (True, False)}
    assert row["energy_j"] == energy[True]
    assert energy[False] != pytest.approx(energy[True], rel=1e-3)  # the test can tell them


def test_a_run_says_how_its_energy_was_measured() -> None:
    from testbed.results.benchmark import energy_method
    from testbed.results.benchmark_tables import energy_label

    new = {"controller": "apf", "energy_method": "integrated"}
    old = {"controller": "apf"}  # a row from before the field: sampled
    where = {"controller": "map"}
    assert energy_method([where, new, new]) == "integrated"
    assert energy_method([where, old]) == "sampled"
    assert energy_method([new, old, where]) == "mixed"  # resumed across the change
    assert energy_label({"energy_method": "integrated"}) == "energy"
    assert energy_label({}) == "energy, sampled"
