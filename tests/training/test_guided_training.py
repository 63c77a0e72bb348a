"""Guided training on many maps: per-map fitness, the curriculum, its files and its resume."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from testbed import train as train_cli
from testbed.control.files import load_controller
from testbed.control.guided import GuidedController
from testbed.errors import SettingError
from testbed.planning.guide import Guidance
from testbed.training.fitness import Penalties, TrainingObjective, normalized_terms


def test_per_map_terms_are_in_plan_lengths_and_a_map_penalty_is_capped() -> None:
    terms = {"path_length": 300.0, "collision": 1000.0, "clearance": 50.0, "tilt": 0.0}
    out = normalized_terms(terms, 200.0, cap=3.0)
    assert out["path_length"] == 1.5  # the path is never capped
    # 5.0 + 0.25 plan lengths of penalty, scaled together to 3.0, in proportion
    assert out["collision"] + out["clearance"] == pytest.approx(3.0)
    assert out["collision"] / out["clearance"] == pytest.approx(20.0)
    assert out["tilt"] == 0.0
    small = normalized_terms({"path_length": 100.0, "clearance": 20.0}, 100.0, cap=3.0)
    assert small == {"path_length": 1.0, "clearance": 0.2}  # under the cap: untouched


def test_a_per_map_objective_needs_its_plans() -> None:
    with pytest.raises(ValueError, match="guides"):
        TrainingObjective(("a.toml",), guidance=Guidance())
    with pytest.raises(ValueError, match="guides"):
        TrainingObjective(("a.toml",), map_cap=3.0)


def _guided(out: Path, generations: int, *extra: str) -> int:
    return train_cli.main(["--maps", "4", "--map-size", "30", "--physics", "kinematic",
                           "--population", "4", "--generations", str(generations),
                           "--seed", "3", "--out", str(out), *extra])


@pytest.fixture(scope="module")
def guided_run(tmp_path_factory) -> Path:  # noqa: ANN001
    out = tmp_path_factory.mktemp("guided") / "run"
    assert _guided(out, 3) == 0
    return out


def test_guided_training_writes_a_guided_controller(guided_run: Path) -> None:
    doc = json.loads((guided_run / "controller.json").read_text())
    tr = doc["training"]
    assert tr["mode"] == "guided" and tr["maps"] == [20000, 20001, 20002, 20003]
    # trained without the run-time rules, and its file steers with them
    assert tr["guidance"] == Guidance().to_dict()
    steers = Guidance(heed_below_plan_m=0.05, lookahead_on_plan=True, rigid=True,
                      share_avoidance=True)
    assert doc["guidance"] == tr["run_guidance"] == steers.to_dict()
    ctrl, _ = load_controller(str(guided_run / "controller.json"))
    assert isinstance(ctrl, GuidedController) and ctrl.guidance == steers
    np.testing.assert_array_equal(ctrl.gfs.genomes[0], doc["genome"])
    # per map: a path as long as its plan scores 1, so the path term is near the map count
    assert 3.0 < doc["fitness_terms"]["path_length"] < 4.0 * 3.0
    assert doc["fitness"] == pytest.approx(sum(doc["fitness_terms"].values()))
    # recorded as trained: the default weights, so no tracking term
    assert tr["penalties"] == asdict(Penalties()) and doc["fitness_terms"]["tracking"] == 0


def test_the_curriculum_goes_from_open_to_cluttered(guided_run: Path) -> None:
    from testbed.sim.world import load_world

    run = json.loads((guided_run / "run.json").read_text())["settings"]
    (first, g1), (second, g2) = run["stages"]
    assert (g1, g2) == (1, 2) and second == [0, 1, 2, 3]
    share = [float(load_world(p).tmap.obstacles.mean()) for p in run["scenarios"]]
    assert len(first) == 2
    assert max(share[i] for i in first) <= min(share[i] for i in range(4) if i not in first)
    for k, gens in ((1, g1), (2, g2)):  # each stage is a GA run of its own, with its log
        log = (guided_run / f"stage-{k}" / "log.jsonl").read_text().splitlines()
        assert len(log) == gens + 1
    assert (guided_run / "stage-1" / "controller.json").exists()


def test_the_fitness_is_what_the_objective_gives_the_best_genome(guided_run: Path) -> None:
    from testbed.training.run import GUIDES_FILE

    run = json.loads((guided_run / "run.json").read_text())["settings"]
    doc = json.loads((guided_run / "controller.json").read_text())
    obj = TrainingObjective(tuple(run["scenarios"]), physics="kinematic",
                            guidance=Guidance(), guides=str(guided_run / GUIDES_FILE),
                            map_cap=run["map_cap"], penalties=Penalties.recorded(run["penalties"]))
    again = obj(np.array([doc["genome"]]))[0]
    assert again.fitness == doc["fitness"]


def test_the_tracking_term_is_each_robots_mean_distance_from_its_path(guided_run: Path) -> None:
    from testbed.training.fitness import _guides
    from testbed.training.run import GUIDES_FILE

    run = json.loads((guided_run / "run.json").read_text())["settings"]
    genome = np.array([json.loads((guided_run / "controller.json").read_text())["genome"]])
    kw = {"physics": "kinematic", "guidance": Guidance(), "guides": str(guided_run / GUIDES_FILE)}
    scenarios = tuple(run["scenarios"])
    plain = TrainingObjective(scenarios, **kw)(genome)[0]
    tracked = TrainingObjective(scenarios, penalties=Penalties(tracking_per_m=7.0), **kw)
    got = tracked(genome)[0]
    _, results = tracked.episodes(genome)
    want = 0.0
    for path, result in zip(_guides(kw["guides"], scenarios), results, strict=True):
        off = np.array([[np.hypot(*(path.points[:, i] - p[:2]).T).min() for i, p in enumerate(row)]
                        for row in result.robot_pos])  # to its thinned path's samples
        want += 7.0 * off.mean(axis=0).sum()
    assert plain.terms["tracking"] == 0.0 and got.terms["tracking"] > 0.0
    # the samples are 0.25 m apart: the exact distance is at most 0.125 m nearer
    assert want - 7.0 * 0.125 * 4 * len(results) <= got.terms["tracking"] <= want + 1e-9
    assert got.fitness == pytest.approx(plain.fitness + got.terms["tracking"])


def test_a_resumed_guided_run_ends_where_an_uninterrupted_one_does(guided_run: Path,
                                                                   tmp_path: Path) -> None:
    """Also for a run begun before the run-time rules (its run.json has no run_guidance):
    it writes its file as trained, as it would have then."""
    import shutil

    part, old = tmp_path / "part", tmp_path / "old"
    assert _guided(part, 2) == 0  # stage 1: 1 generation, stage 2: 1
    shutil.copytree(part, old)
    run_file = old / "run.json"
    doc = json.loads(run_file.read_text())
    del doc["settings"]["run_guidance"]
    run_file.write_text(json.dumps(doc))
    whole = json.loads((guided_run / "controller.json").read_text())
    for run, steers in ((part, whole["guidance"]), (old, Guidance().to_dict())):
        assert train_cli.main(["--resume", str(run), "--generations", "3"]) == 0
        resumed = json.loads((run / "controller.json").read_text())
        assert resumed["genome"] == whole["genome"] and resumed["fitness"] == whole["fitness"]
        assert resumed["guidance"] == steers
    assert whole["guidance"] != Guidance().to_dict()


def test_the_guidance_option_trains_with_it_and_records_it(guided_run: Path,
                                                            tmp_path: Path, capsys) -> None:  # noqa: ANN001
    """--guidance reaches the episodes (another genome wins here than with the default) and
    both files; a bad one, a reactive run's or one on a resume is one line and status 2."""
    out = tmp_path / "look"
    assert _guided(out, 3, "--guidance", "lookahead_clearance_m=3",
                   "--guidance", "lookahead-m=2.5") == 0
    want = {**Guidance().to_dict(), "lookahead_clearance_m": 3.0, "lookahead_m": 2.5}
    steers = {**want, "heed_below_plan_m": 0.05, "lookahead_on_plan": True, "rigid": True,
              "share_avoidance": True}
    doc = json.loads((out / "controller.json").read_text())
    assert doc["training"]["guidance"] == want and doc["guidance"] == steers
    assert json.loads((out / "run.json").read_text())["settings"]["guidance"] == want
    ctrl, _ = load_controller(str(out / "controller.json"))
    assert ctrl.guidance == Guidance(**steers)
    default = json.loads((guided_run / "controller.json").read_text())
    assert doc["fitness"] != default["fitness"]
    capsys.readouterr()
    for extra, message in ((["--guidance", "lookahead_m=0"], "'lookahead_m' must be"),
                           (["--guidance", "look=1"], "NAME one of margin_m"),
                           (["--guidance", "headings=2.5"], "'headings' must be an integer"),
                           (["--guidance", "heed_below_plan_m=-0.1"],
                            "the value must be a finite number >= 0"),
                           (["--guidance", "lookahead_on_plan=2"], "must be true or false"),
                           (["--run-guidance", "margin_m=1"], "NAME one of lookahead_m"),
                           (["--run-guidance", "lookahead_m=0"], "'lookahead_m' must be"),
                           (["--mode", "reactive", "--scenarios", "train-1", "--run-guidance",
                             "lookahead_m=2"], "--run-guidance is for a guided run"),
                           (["--mode", "reactive", "--scenarios", "train-1", "--guidance",
                             "lookahead_m=2"], "--guidance is for a guided run"),
                           (["--mode", "reactive", "--scenarios", "train-1", "--penalty",
                             "tracking_per_m=5"], "--penalty tracking_per_m is for a guided")):
        assert train_cli.main([*extra, "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "bad" / "maps").exists()  # refused before any map was made
    assert train_cli.main(["--resume", str(out), "--guidance", "lookahead_m=3"]) == 2
    assert "--guidance cannot change a run being resumed" in capsys.readouterr().err
    assert train_cli.main(["--resume", str(out), "--run-guidance", "lookahead_m=3"]) == 2
    assert "--run-guidance cannot change a run being resumed" in capsys.readouterr().err


def test_the_run_guidance_changes_the_file_not_the_training(guided_run: Path,
                                                            tmp_path: Path) -> None:
    """--run-guidance changes only how the written file steers: the run trains to the
    default run's genome and fitness, and records both guidances."""
    out = tmp_path / "steer"
    assert _guided(out, 3, "--run-guidance", "lookahead_m=3",
                   "--run-guidance", "heed_below_plan_m=none") == 0
    doc = json.loads((out / "controller.json").read_text())
    default = json.loads((guided_run / "controller.json").read_text())
    assert doc["genome"] == default["genome"] and doc["fitness"] == default["fitness"]
    want = Guidance(lookahead_m=3.0, lookahead_on_plan=True, rigid=True, share_avoidance=True)
    assert doc["guidance"] == doc["training"]["run_guidance"] == want.to_dict()
    assert doc["training"]["guidance"] == Guidance().to_dict()
    for stage in ("stage-1", "stage-2"):  # a stage's best file steers as the run's does
        assert json.loads((out / stage / "controller.json").read_text())["guidance"] == \
            want.to_dict()


def test_every_yes_or_no_guidance_setting_parses_as_one() -> None:
    """A flag such as tilt_on_feet takes true or false like the others, never a number."""
    from dataclasses import fields

    from testbed.training.steering import parse_guidance

    flags = [f.name for f in fields(Guidance) if isinstance(f.default, bool)]
    assert {"lookahead_on_plan", "rigid", "share_avoidance", "tilt_on_feet"} <= set(flags)
    assert parse_guidance(["tilt_on_feet=true"]).tilt_on_feet is True
    assert parse_guidance(["tilt_on_feet=0"]).tilt_on_feet is False
    for name in flags:
        with pytest.raises(SettingError, match="must be true or false"):
            parse_guidance([f"{name}=2"])


def test_the_run_time_rules_go_on_only_where_the_training_left_them_off() -> None:
    from testbed.training.steering import RUN_RULES, STEERING, run_guidance

    assert run_guidance(Guidance()) == Guidance(**RUN_RULES)
    assert RUN_RULES == {"heed_below_plan_m": 0.05, "lookahead_on_plan": True, "rigid": True,
                         "share_avoidance": True}
    trained = Guidance(heed_below_plan_m=0.2, margin_m=0.3)  # a rule the training set stays
    assert run_guidance(trained) == Guidance(heed_below_plan_m=0.2, margin_m=0.3,
                                             lookahead_on_plan=True, rigid=True,
                                             share_avoidance=True)
    off = run_guidance(Guidance(), ["heed_below_plan_m=none", "lookahead_on_plan=0",
                                    "rigid=0"])  # the shared pushes go with rigid steering
    assert off == Guidance()
    assert run_guidance(Guidance(), ["share_avoidance=false"]) == Guidance(
        heed_below_plan_m=0.05, lookahead_on_plan=True, rigid=True)
    with pytest.raises(SettingError, match="'share_avoidance' needs 'rigid'"):
        run_guidance(Guidance(), ["rigid=false", "share_avoidance=true"])
    assert run_guidance(trained, ["lookahead-m=2.5"]).lookahead_m == 2.5
    assert set(STEERING) < {f for f in Guidance().to_dict()}
    for bad, message in ((["spacing_m=0.5"], "NAME one of lookahead_m"),
                         (["heed_below_plan_m=-1"], "finite number >= 0"),
                         (["lookahead_on_plan=yes"], "must be true or false"),
                         (["tilt_on_feet=true"], "NAME one of lookahead_m"),  # the plan's
                         (["whole_map_to_goal=true"], "NAME one of lookahead_m"),  # a re-plan's
                         (["hazard_m=none"], "NAME one of lookahead_m"),
                         (["lookahead_m=0"], "'lookahead_m' must be")):
        with pytest.raises(SettingError, match=message):
            run_guidance(Guidance(), bad)


def test_the_two_guidance_rules_are_off_by_default_and_switch_on_by_name() -> None:
    """``heed_below_plan_m=S`` and ``lookahead_on_plan=true`` (or 1) switch the rules on;
    ``none`` and ``false`` (or 0) give the default, a file without them."""
    from testbed.training.steering import parse_guidance

    assert parse_guidance(()) == Guidance() == Guidance.from_dict({})
    assert Guidance().heed_below_plan_m is None and not Guidance().lookahead_on_plan
    on = parse_guidance(["heed_below_plan_m=0.05", "lookahead-on-plan=True"])
    assert on == Guidance(heed_below_plan_m=0.05, lookahead_on_plan=True)
    assert parse_guidance(["lookahead_on_plan=1", "heed_below_plan_m=none"]) == Guidance(
        lookahead_on_plan=True)
    assert parse_guidance(["lookahead_on_plan=0"]) == Guidance()


def _training_episodes(out: Path, guidance: Guidance) -> tuple[TrainingObjective, list, list]:
    """A finished run's objective, rebuilt from its run.json with ``guidance``, its worlds,
    and its best genome's training episodes on them."""
    from testbed.training.run import GUIDES_FILE

    doc = json.loads((out / "controller.json").read_text())
    run = json.loads((out / "run.json").read_text())["settings"]
    obj = TrainingObjective(tuple(run["scenarios"]), physics="kinematic", guidance=guidance,
                            guides=str(out / GUIDES_FILE), map_cap=run["map_cap"],
                            penalties=Penalties.recorded(run["penalties"]))
    worlds, trained = obj.episodes(np.array(doc["genome"]))
    return obj, worlds, trained


def _any_differs(a: list, b: list) -> bool:
    """Whether some episode of two runs on the same worlds moved otherwise."""
    return any(x.robot_pos.shape != y.robot_pos.shape or not np.allclose(x.robot_pos,
                                                                          y.robot_pos)
               for x, y in zip(a, b, strict=True))


def test_training_drives_the_guidance_rules_as_its_controller_file_does(
        tmp_path: Path) -> None:
    """A run with both rules records them, and its training episodes (the stored plans, the
    clearance read on each map, the look-ahead along the plan) are step for step those of its
    controller file bound to the same maps (which plans them anew); without either rule they
    differ."""
    from dataclasses import replace

    from testbed.episodes.runner import run_episodes

    out = tmp_path / "rules"
    assert _guided(out, 2, "--guidance", "heed_below_plan_m=0.05",
                   "--guidance", "lookahead_on_plan=true", "--run-guidance", "rigid=false") == 0
    doc = json.loads((out / "controller.json").read_text())
    run = json.loads((out / "run.json").read_text())["settings"]
    want = Guidance(heed_below_plan_m=0.05, lookahead_on_plan=True)
    assert doc["guidance"] == run["guidance"] == want.to_dict()
    guidance = Guidance.from_dict(doc["guidance"])
    obj, worlds, trained = _training_episodes(out, guidance)
    ctrl = load_controller(str(out / "controller.json"))[0]
    assert isinstance(ctrl, GuidedController) and ctrl.guidance == want
    loaded = run_episodes(worlds, ctrl, "kinematic", stall=obj.stall)
    for a, b in zip(trained, loaded, strict=True):
        assert a.reason == b.reason
        np.testing.assert_array_equal(a.robot_pos, b.robot_pos)
    for change in ({"heed_below_plan_m": None}, {"lookahead_on_plan": False}):
        plain = run_episodes(worlds, replace(ctrl, guidance=replace(guidance, **change)),
                             "kinematic", stall=obj.stall)
        assert _any_differs(trained, plain), change


def test_a_rigid_training_drives_as_its_controller_file_does(tmp_path: Path) -> None:
    """Trained with rigid steering and shared pushes (`testbed.control.rigid`), the training
    episodes are step for step those of its file, which records both; the robot-level
    steering of the same file drives otherwise."""
    from dataclasses import replace

    from testbed.episodes.runner import run_episodes

    out = tmp_path / "rigid"
    assert _guided(out, 2, "--guidance", "rigid=true", "--guidance", "share_avoidance=1") == 0
    run = json.loads((out / "run.json").read_text())["settings"]
    assert run["guidance"]["rigid"] and run["guidance"]["share_avoidance"]
    guidance = Guidance.from_dict(run["guidance"])
    obj, worlds, trained = _training_episodes(out, guidance)
    ctrl = load_controller(str(out / "controller.json"))[0]
    assert ctrl.guidance.rigid and ctrl.guidance.share_avoidance
    steered = replace(ctrl, guidance=guidance)  # as trained (the file adds the other rules)
    loaded = run_episodes(worlds, steered, "kinematic", stall=obj.stall)
    for a, b in zip(trained, loaded, strict=True):
        assert a.reason == b.reason
        np.testing.assert_array_equal(a.robot_pos, b.robot_pos)
        assert b.link is not None and b.link["carries"] == "FIS2 pushes"
    own = run_episodes(worlds, replace(steered, guidance=replace(
        guidance, rigid=False, share_avoidance=False)), "kinematic", stall=obj.stall)
    assert _any_differs(trained, own)


def test_maps_need_the_guided_mode(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    assert train_cli.main(["--mode", "reactive", "--maps", "3", "--out",
                           str(tmp_path / "r")]) == 2
    assert "--maps trains a guided GFS" in capsys.readouterr().err
    assert train_cli.main(["--maps", "0", "--out", str(tmp_path / "s")]) == 2
    assert "nothing to train on" in capsys.readouterr().err
    assert train_cli.main(["--map-size", "5", "--out", str(tmp_path / "t")]) == 2
    assert "--map-size" in capsys.readouterr().err


def test_an_orbital_run_trains_on_rock_fields_and_records_them(tmp_path: Path,
                                                               capsys) -> None:  # noqa: ANN001
    """--world orbital writes the training maps with the orbital world's rock field, the small
    rocks off the prior and a sensing range, fixed before any episode; the run records it and
    a resume keeps it."""
    import tomllib

    out = tmp_path / "orbital"
    assert _guided(out, 1, "--world", "orbital", "--rock-abundance", "0.1",
                   "--sensing-range", "8", "--replanning", "none") == 0
    maps = sorted((out / "maps").glob("gen-*.toml"))
    assert len(maps) == 4
    for path in maps:
        doc = tomllib.loads(path.read_text())
        assert doc["terrain"]["rocks"]["abundance"] == 0.1
        assert doc["terrain"]["rocks"]["detect_m"] == 1.5
        assert doc["sensing"]["range_m"] == 8.0
    tr = json.loads((out / "controller.json").read_text())["training"]
    assert tr["world"] == {"kind": "orbital", "rock_abundance": 0.1, "sensing_range_m": 8.0}
    assert train_cli.main(["--resume", str(out), "--generations", "2"]) == 0
    again = json.loads((out / "controller.json").read_text())["training"]
    assert again["world"] == tr["world"]
    for extra, fragment in ((["--rock-abundance", "0.1"], "need --world orbital"),
                            (["--world", "orbital", "--rock-abundance", "1.5"], "[0, 1]"),
                            (["--world", "orbital", "--sensing-range", "0.5"], "must exceed"),
                            (["--mode", "reactive", "--world", "orbital"], "guided run")):
        try:
            code = train_cli.main([*extra, "--out", str(tmp_path / "bad")])
        except SystemExit as stop:  # a usage error, from the parser
            code = stop.code
        assert code == 2
        assert fragment in capsys.readouterr().err
