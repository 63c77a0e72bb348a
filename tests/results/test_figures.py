"""Figures: the trajectory figure frames where the team drove on a large map."""

from __future__ import annotations

import numpy as np

from testbed.control.apf import APFController
from testbed.episodes.runner import run_episode
from testbed.results.figures import team_region, trajectory_figure
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world

from _support import SCENARIO_DIR


def test_a_large_map_is_framed_around_the_team(write_scenario, flat_doc, tmp_path) -> None:
    flat_doc["terrain"].update(size_m=400.0, resolution_m=1.0)
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [300.0, 300.0], "radius": 20.0, "height_m": 3.0}]
    world = build_world(load_scenario(write_scenario(flat_doc)))
    result = run_episode(world, APFController(), "kinematic")
    region = team_region(world, result.robot_pos[..., :2])
    assert region is not None
    x0, x1, y0, y1 = region
    assert x1 - x0 == y1 - y0 < 0.5 * 400  # square, and much smaller than the map
    xy = np.concatenate([result.robot_pos[..., :2].reshape(-1, 2), world.scenario.team.target])
    assert (xy[:, 0] > x0).all() and (xy[:, 0] < x1 - 9).all()  # a margin of >= 10 m, but
    assert (xy[:, 1] > y0).all() and (xy[:, 1] < y1 - 9).all()  # where the map ends:
    assert x0 == y0 == -0.5  # the view is moved onto the map (cell edges at -0.5 m)
    assert trajectory_figure(result, world, tmp_path / "t.png").stat().st_size > 10_000


def test_a_paper_map_shows_whole() -> None:
    world = build_world(load_scenario(SCENARIO_DIR / "train-1.toml"))
    xy = np.stack([world.scenario.team.initial, world.scenario.team.target])
    assert team_region(world, xy) is None


ROCKS = {"abundance": 0.19, "seed": 4, "detect_m": 1.0}  # some rocks on the prior, most not


def _layers(world) -> tuple[list, list[str]]:  # noqa: ANN001
    """The images and the legend labels `draw_known` puts on a fresh axes."""
    from testbed.results.maps import draw_known, plt

    fig, ax = plt.subplots()
    draw_known(ax, world)
    images, labels = list(ax.images), ax.get_legend_handles_labels()[1]
    plt.close(fig)
    return images, labels


def test_unmapped_rocks_and_truth_only_obstacles_have_their_own_colours(
        write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    """The figures draw the prior's obstacles, the truth's extra cells and the unmapped rocks
    (with legend entries); a world without rocks draws its one map as before."""
    from testbed.results.figures import terrain_figure
    from testbed.results.maps import draw_traversability, plt

    plain = build_world(load_scenario(write_scenario(flat_doc)))
    images, labels = _layers(plain)
    assert len(images) == 1 and labels == []
    fig, ax = plt.subplots()
    draw_traversability(ax, plain.tmap)
    np.testing.assert_array_equal(images[0].get_array(), ax.images[0].get_array())
    plt.close(fig)
    flat_doc["terrain"]["rocks"] = dict(ROCKS)
    world = build_world(load_scenario(write_scenario(flat_doc)))
    n = len(world.unmapped_rocks)
    assert 0 < n < len(world.rocks)
    images, labels = _layers(world)
    assert len(images) == 2 and labels == ["obstacle off the prior map",
                                           f"unmapped rock ({n})"]
    np.testing.assert_array_equal(images[0].get_array(), world.prior_tmap.traversable)
    hidden = world.tmap.obstacles & ~world.prior_tmap.obstacles
    np.testing.assert_array_equal(~images[1].get_array().mask, hidden)
    result = run_episode(world, APFController(), "kinematic")
    assert trajectory_figure(result, world, tmp_path / "t.png").stat().st_size > 10_000
    assert terrain_figure(world, tmp_path / "terrain.png").stat().st_size > 10_000
