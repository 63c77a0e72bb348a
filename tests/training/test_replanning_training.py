"""Training on the orbital world: episodes that re-plan, the maps admitted, the file written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from testbed import train as train_cli
from testbed.control.files import load_controller
from testbed.control.guided import GuidedController
from testbed.control.replanning import Replanning
from testbed.errors import SettingError
from testbed.planning.guide import Guidance
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world
from testbed.training.fitness import TrainingObjective, scenario_paths, write_guides
from testbed.training.steering import ORBITAL_REPLANNING, parse_replanning
from testbed.training.worlds import admitted_seeds

REPO = Path(__file__).resolve().parents[2]


def test_a_re_planning_objective_goes_round_what_the_prior_lacked(hidden_rock_file: Path,
                                                                  tmp_path: Path) -> None:
    """The same genome on the same map: following its prior's plan it stalls at the rock (a
    penalty of more than a plan length); re-planning as its robots sense the ground, it goes
    round and delivers the box (no penalty at all)."""
    paths = scenario_paths([hidden_rock_file])
    world = build_world(load_scenario(hidden_rock_file))
    guides = tmp_path / "guides.npz"
    write_guides([world], Guidance(), paths, guides)
    genome = np.asarray(json.loads((REPO / "models" / "controller_guided.json").read_text()
                                   )["genome"])
    common = {"physics": "kinematic", "guidance": Guidance(), "guides": str(guides),
              "map_cap": 3.0}
    blind = TrainingObjective(paths, **common)(genome[None])[0]
    seeing = TrainingObjective(paths, replanning=Replanning(), **common)(genome[None])[0]
    assert blind.terms["collision"] + blind.terms["tolerance"] > 1.0  # stalled at the rock
    penalties = {k: v for k, v in seeing.terms.items() if k != "path_length"}
    assert not any(penalties.values()), penalties  # delivered, clear of it
    assert seeing.fitness < blind.fitness
    with pytest.raises(ValueError, match="guidance"):
        TrainingObjective(paths, replanning=Replanning())


def test_the_replanning_settings_of_a_run() -> None:
    assert parse_replanning((), orbital=False) is None
    assert parse_replanning((), orbital=True) == Replanning(**ORBITAL_REPLANNING)
    assert parse_replanning(("none",), orbital=True) is None
    asked = parse_replanning(("clearance_extra_m=0.4", "stall-s=5"), orbital=False)
    assert asked == Replanning(**{**ORBITAL_REPLANNING, "clearance_extra_m": 0.4,
                                  "stall_s": 5.0})
    assert parse_replanning(("whole_map_to_goal=true",), orbital=False).whole_map_to_goal
    assert parse_replanning(("detour_check_m=10",), orbital=False).detour_check_m == 10.0
    assert parse_replanning(("detour_check_m=none", "hazard_m=none"), orbital=False) == \
        Replanning(**ORBITAL_REPLANNING)
    for items, fragment in ((("none", "stall_s=5"), "none cannot go with NAME=VALUE"),
                            (("whole_map_to_goal=2",), "the value must be true or false"),
                            (("rigid=true",), "'rigid=true': expected NAME=VALUE"),
                            (("link=1",), "'link=1': expected NAME=VALUE"),
                            (("stall_s=-1",), "'stall_s=-1': the value must be"),
                            (("rejoin_m=x",), "'x' is not a number")):
        with pytest.raises(SettingError, match=f"^--replanning .*{fragment}"):
            parse_replanning(items, orbital=True)


def test_only_orbital_maps_with_a_way_are_admitted(monkeypatch, tmp_path: Path  # noqa: ANN001
                                                    ) -> None:
    """The rule reads each map's yardstick plan and nothing else; the known world takes the
    seeds as they come; too few maps with a way is a setting error."""
    import testbed.results.yardstick as ys
    from testbed.scenario.generate import write_training_maps

    asked = {}

    def every_other(world):  # noqa: ANN001, ANN202 - a plan on the even seeds only
        asked[world.scenario.name] = world
        return (object(), 1.0) if int(world.scenario.name.split("-")[1]) % 2 == 0 else (None,
                                                                                         None)

    monkeypatch.setattr(ys, "yardstick", every_other)
    world = {"rock_abundance": 0.05, "sensing_range_m": 8.0}
    assert admitted_seeds(100, 3, 30.0, None) == (100, 101, 102)
    assert not asked  # the known world asks nothing
    assert admitted_seeds(100, 3, 30.0, world) == (100, 102, 104)
    assert list(asked) == ["gen-100", "gen-101", "gen-102", "gen-103", "gen-104"]
    # the rule reads the very map the run then trains on: its truth, prior and sensing
    path, = write_training_maps([103], tmp_path, 30.0, (0.05, 8.0))
    trained = build_world(load_scenario(path))
    judged = asked["gen-103"]
    assert judged.sensing_range_m == trained.sensing_range_m == 8.0
    np.testing.assert_array_equal(judged.ground.elevation, trained.ground.elevation)
    np.testing.assert_array_equal(judged.prior_ground.elevation, trained.prior_ground.elevation)
    asked.clear()
    with pytest.raises(SettingError, match="only 1 of 3 orbital maps from seed 101"):
        admitted_seeds(101, 3, 30.0, world, tries=1)
    monkeypatch.setattr(ys, "yardstick", lambda world: (None, None))
    with pytest.raises(SettingError, match="only 0 of 8 orbital maps from seed 100 .* 0.05"):
        admitted_seeds(100, 2, 30.0, world)  # four tries a map, by default



def test_an_orbital_run_re_plans_and_its_file_does_too(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    """--world orbital trains with re-planning in the loop by default; the run and its
    controller file record it, the file loads as a re-planning guided GFS, and a bad or
    misplaced --replanning is one line and exit status 2."""
    out = tmp_path / "run"
    assert train_cli.main(["--maps", "2", "--map-size", "30", "--physics", "kinematic",
                           "--population", "2", "--generations", "1", "--seed", "1",
                           "--world", "orbital", "--rock-abundance", "0.03",
                           "--replanning", "stall_s=6", "--out", str(out)]) == 0
    doc = json.loads((out / "controller.json").read_text())
    expected = Replanning(**{**ORBITAL_REPLANNING, "stall_s": 6.0})
    assert doc["replanning"]["stall_s"] == 6.0
    assert doc["training"]["replanning"] == doc["replanning"]
    ctrl, _ = load_controller(str(out / "controller.json"))
    assert isinstance(ctrl, GuidedController) and ctrl.replanning == expected
    run = json.loads((out / "run.json").read_text())["settings"]
    assert run["replanning"] == doc["replanning"]
    for flag, value in (("--replanning", "none"), ("--world", "known"),
                        ("--rock-abundance", "0.1")):
        assert train_cli.main(["--resume", str(out), flag, value]) == 2
        assert f"{flag} cannot change" in capsys.readouterr().err
    for extra, fragment in ((["--replanning", "stall_s=-2"], ">= 0"),
                            (["--replanning", "none", "--replanning", "stall_s=2"],
                             "cannot go with"),
                            (["--mode", "reactive", "--replanning", "none"], "guided run")):
        assert train_cli.main([*extra, "--out", str(tmp_path / "bad")]) == 2
        err = capsys.readouterr().err
        assert fragment in err and err.count("\n") == 1
