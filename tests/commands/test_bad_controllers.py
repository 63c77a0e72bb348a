"""Bad controller files: one line naming the problem, exit status 2; odd but valid ones load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from testbed import evaluate as evaluate_cli

from _support import REPO, one_line


@pytest.mark.parametrize(("text", "fragment"), [
    ('{"type": "gfs", "genome": [0.5], "universes": {}}', "genome"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"type": "apf", "params": {"k_att": NaN}}', "finite"),
    ('{"type": "apf", "params": {"v_max": -4}}', "finite number >= 0"),
    ('{"type": "apf", "params": {"k_att": 1' + "0" * 400 + "}}", "finite number >= 0"),
    ('{"type": "apf", "params": {"k_att": "5"}}', "finite number >= 0"),
    ('{"type": "apf", "params": {"k_att": true}}', "finite number >= 0"),
    ('{"type": "apf", "params": {"influence_m": 0.8}}', "must exceed 'margin_m'"),
    ('{"type": "apf", "params": {"influence_m": 0.5}}', "must exceed 'margin_m'"),
    ('{"type": "apf", "params": {"goal_radius_m": 0}}', "goal_radius_m"),
], ids=["short-genome", "deep-nesting", "apf-nan", "apf-negative", "apf-huge-int", "apf-string",
        "apf-bool", "apf-influence-at-the-default-margin", "apf-influence-under-it",
        "apf-zero-goal-radius"])
def test_bad_controller_values(write_scenario, flat_doc, tmp_path, capsys, text: str,
                               fragment: str) -> None:
    bad = tmp_path / "c.json"
    bad.write_text(text)
    one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--controller", str(bad), "--physics", "kinematic",
                                         "--out", str(tmp_path / "e")]), fragment)


def test_unusual_but_valid_controller_files(tmp_path) -> None:
    from testbed.control.apf import APFController
    from testbed.control.files import load_controller

    apf = tmp_path / "apf.json"
    apf.write_text('{"type": "apf", "params": {"margin_m": 2, "k_att": 1}}')
    assert load_controller(str(apf))[0] == APFController(margin_m=2.0, k_att=1.0)
    shipped = REPO / "models" / "controller.json"
    bom = tmp_path / "bom.json"  # written by an editor that adds a byte-order mark
    bom.write_bytes(b"\xef\xbb\xbf" + shipped.read_bytes())
    assert np.array_equal(load_controller(str(bom))[0].genomes,
                          load_controller(str(shipped))[0].genomes)


@pytest.mark.parametrize(("universe", "genome_gene"), [
    ("NaN", 0.5), ("1e400", 0.5), ("2.0", int("1" + "0" * 400)), ('"5"', 0.5), ("true", 0.5),
    ("1e300", 0.5), ("0", 0.5), ("-3", 0.5)],
    ids=["nan-universe", "infinite-universe", "huge-int-gene", "string-universe",
         "bool-universe", "huge-universe", "zero-universe", "negative-universe"])
def test_bad_gfs_numbers(write_scenario, flat_doc, tmp_path, capsys, universe: str,
                         genome_gene: float) -> None:
    doc = json.loads((REPO / "models" / "controller.json").read_text())
    doc["genome"][0] = genome_gene
    text = json.dumps(doc).replace('"target_distance_m": ' + json.dumps(
        doc["universes"]["target_distance_m"]), f'"target_distance_m": {universe}')
    bad = tmp_path / "c.json"
    bad.write_text(text)
    one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--controller", str(bad), "--physics", "kinematic",
                                         "--out", str(tmp_path / "e")]), str(bad))


@pytest.mark.parametrize(("guidance", "fragment"), [
    ('"near"', "'guidance' must be an object"),
    ('{"margin_m": -0.5}', "'margin_m' must be a finite number >= 0"),
    ('{"lookahead_m": NaN}', "'lookahead_m' must be a finite number > 0"),
    ('{"headings": 7.5}', "'headings' must be an integer"),
    ('{"speed": 2}', "unknown guidance setting 'speed'"),
], ids=["not-an-object", "negative-margin", "nan-lookahead", "fractional-headings",
        "unknown-key"])
def test_bad_guidance(write_scenario, flat_doc, tmp_path, capsys, guidance: str,
                      fragment: str) -> None:
    doc = json.loads((REPO / "models" / "controller.json").read_text())
    text = json.dumps({**doc, "guidance": "@"}).replace('"@"', guidance)
    bad = tmp_path / "c.json"
    bad.write_text(text)
    one_line(capsys, evaluate_cli.main(["--scenario", str(write_scenario(flat_doc)),
                                         "--controller", str(bad), "--physics", "kinematic",
                                         "--out", str(tmp_path / "e")]), fragment)


def test_a_guided_file_drives_along_its_plan(write_scenario, flat_doc, tmp_path) -> None:
    """A controller file with a guidance object loads as a guided GFS, and the runner binds
    it to its map: on the flat map its robots follow the plan and arrive."""
    from testbed.control.files import load_controller
    from testbed.control.guided import GuidedController
    from testbed.episodes.metrics import episode_metrics
    from testbed.episodes.runner import run_episode
    from testbed.sim.world import load_world

    doc = json.loads((REPO / "models" / "controller.json").read_text())
    path = tmp_path / "g.json"
    path.write_text(json.dumps({**doc, "guidance": {"lookahead_m": 3.0}}))
    ctrl, _ = load_controller(str(path))
    assert isinstance(ctrl, GuidedController) and ctrl.guidance.lookahead_m == 3.0
    with pytest.raises(TypeError, match="bound"):
        ctrl(None)
    world = load_world(write_scenario(flat_doc))
    assert episode_metrics(run_episode(world, ctrl, "kinematic"), world).success
