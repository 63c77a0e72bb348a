"""The plan store: a stored plan is the plan computed, and any change of input plans anew."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from testbed.planning import guide, store
from testbed.planning.guide import Guidance, guide_plan
from testbed.planning.lattice import LatticePlanner
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world


def _world(write_scenario, flat_doc, tmp_path, wall_to_y: int, goal_y: float = 8.0):  # noqa: ANN001, ANN202
    elev = np.zeros((61, 61))
    elev[:wall_to_y, 29:32] = 3.0
    name = f"wall{wall_to_y}_{goal_y:g}"
    np.save(tmp_path / f"{name}.npy", elev)
    flat_doc["terrain"] = {"source": "file", "path": f"{name}.npy", "resolution_m": 0.5}
    flat_doc["team"] = {"initial": [[4, 9], [6, 9], [6, 7], [4, 7]],
                        "target": [[24, goal_y + 1], [26, goal_y + 1], [26, goal_y - 1],
                                   [24, goal_y - 1]]}
    return build_world(load_scenario(write_scenario(flat_doc, f"{name}.toml")))


def _planned(monkeypatch) -> list[int]:  # noqa: ANN001
    """Counts the plans actually computed from here on."""
    calls = []
    plan = LatticePlanner.plan

    def counted(self, start, goal):  # noqa: ANN001, ANN202
        calls.append(1)
        return plan(self, start, goal)

    monkeypatch.setattr(LatticePlanner, "plan", counted)
    return calls


def test_a_stored_plan_is_the_computed_one_and_new_inputs_plan_anew(
        write_scenario, flat_doc, tmp_path, monkeypatch) -> None:  # noqa: ANN001
    where = tmp_path / "plans"
    monkeypatch.setenv(store.ENV, str(where))
    calls = _planned(monkeypatch)
    world = _world(write_scenario, flat_doc, tmp_path, 45)
    first = guide_plan(world, Guidance())
    assert first is not None and len(calls) == 1 and len(list(where.glob("*.npz"))) == 1
    assert guide_plan(world, Guidance()) is first  # in the process: not even read again
    guide._PLANS.clear()  # another process: only the store remembers
    again = guide_plan(build_world(world.scenario), Guidance())
    assert len(calls) == 1  # read, not planned
    for f in fields(first):  # bit for bit
        np.testing.assert_array_equal(getattr(again, f.name), getattr(first, f.name))
    assert type(again.length_m) is float
    # a different margin, goal or map is a different plan
    guide_plan(world, Guidance(margin_m=0.25))
    guide_plan(_world(write_scenario, flat_doc, tmp_path, 45, goal_y=10.0), Guidance())
    guide_plan(_world(write_scenario, flat_doc, tmp_path, 40), Guidance())
    assert len(calls) == 4 and len(list(where.glob("*.npz"))) == 4


def test_no_plan_is_stored_too_and_a_broken_entry_is_planned_again(
        write_scenario, flat_doc, tmp_path, monkeypatch) -> None:  # noqa: ANN001
    where = tmp_path / "plans"
    monkeypatch.setenv(store.ENV, str(where))
    calls = _planned(monkeypatch)
    walled = _world(write_scenario, flat_doc, tmp_path, 61)  # the wall closes the map
    assert guide_plan(walled, Guidance()) is None and len(calls) == 1
    guide._PLANS.clear()
    assert guide_plan(walled, Guidance()) is None and len(calls) == 1  # "no plan" was stored
    (entry,) = where.glob("*.npz")
    entry.write_bytes(b"not an npz")
    guide._PLANS.clear()
    assert guide_plan(walled, Guidance()) is None and len(calls) == 2
    assert not list(where.glob("*.tmp"))


def test_without_the_variable_nothing_is_stored(write_scenario, flat_doc, tmp_path,
                                                monkeypatch) -> None:  # noqa: ANN001
    monkeypatch.delenv(store.ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    assert guide_plan(_world(write_scenario, flat_doc, tmp_path, 45), Guidance()) is not None
    assert not list(tmp_path.rglob("*.npz"))


def test_the_key_changes_with_every_input() -> None:
    """Each input of a plan (mask, cell size, attach points, poses, settings) is in its key."""
    rng = np.random.default_rng(0)
    base = dict(traversable=rng.random((20, 30)) > 0.2, cell=(0.5, 0.5),
                offsets=np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]]),
                poses=np.array([[3.0, 4.0, 0.0], [12.0, 8.0, 1.5]]),
                settings=(1.0, 1.0, 32, 0.5, 10.0))
    key = store.plan_key(**base)
    assert key == store.plan_key(**base) and len(key) == 64
    flipped = base["traversable"].copy()
    flipped[7, 11] = ~flipped[7, 11]
    changes = [("traversable", flipped), ("traversable", base["traversable"].reshape(30, 20)),
               ("cell", (0.5, 0.25)), ("offsets", base["offsets"] * 1.5),
               ("poses", base["poses"] + [[0.0, 0.0, 1e-9], [0.0, 0.0, 0.0]]),
               ("settings", (1.0, 1.0, 16, 0.5, 10.0)), ("settings", (0.9, 1.0, 32, 0.5, 10.0))]
    keys = {store.plan_key(**{**base, name: value}) for name, value in changes}
    assert len(keys) == len(changes) and key not in keys
