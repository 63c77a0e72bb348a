"""BENCHMARKS.md's many-map tables are written from benchmark.json, block by block."""

from __future__ import annotations

import json
import subprocess
import sys

from _support import REPO, bench_module


def tables_module():  # noqa: ANN201 - bench/tables.py, a script, as a module
    return bench_module("tables")


def _doc() -> dict:
    stats = {"n": 10, "successes": 9, "success_ci95": [0.6, 0.98], "reached": 10,
             "collision_rate": 0.1, "timeout_rate": 0.0, "tilt_violation_rate": 0.1,
             "ratio_to_planner_median": 1.004, "ratio_to_planner_p90": 1.03,
             "energy_j_median": 2300.0, "energy_per_m_j_median": 28.4,
             "internal_force_p95_n_median": 250.2, "wall_s": 100.0,
             "ends": {"collision": 1, "success": 9}}
    return {"maps": 10, "plans_found": 10, "common": {"maps": 9, "gfs-guided": 1.002, "apf": None},
            "controllers": {"gfs-guided": stats,
                            "apf": {**stats, "successes": 0, "energy_j_median": None,
                                    "ratio_to_planner_median": None,
                                    "internal_force_p95_n_median": float("nan")}},
            "provenance": {"commit": "abcdef0123", "cpu": "AMD EPYC, 2 vCPUs"},
            "settings": {"controllers": [["gfs-guided", "x.json"], ["apf", "apf"]]},
            "energy_method": "integrated"}


def test_the_named_blocks_are_rewritten_and_the_rest_kept(tmp_path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "benchmark.json").write_text(json.dumps(_doc()))
    md = tmp_path / "B.md"
    md.write_text("# B\n\n<!-- table: a -->\nold\n<!-- /table -->\n\nprose\n"
                  "<!-- table: b -->\nkept\n<!-- /table -->\n")
    proc = subprocess.run([sys.executable, str(REPO / "bench" / "run_all.py"), "--write",
                           str(md), "--run", f"a={run}", "--tables-only"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    text = md.read_text()
    assert "old" not in text and "kept" in text and "prose" in text
    row = next(line for line in text.splitlines() if line.startswith("| gfs-guided"))
    assert row == ("| gfs-guided | 9/10 [0.60, 0.98] | 10 | 1 | 0 | 1 | 1.004, 1.030 | 1.002 | "
                   "2.30 | 28 | 250 |")
    nothing = next(line for line in text.splitlines() if line.startswith("| apf"))
    assert nothing.endswith("| -, 1.030 | - | - | 28 | - |")  # none (JSON null) and NaN
    assert text.index("| gfs-guided") < text.index("| apf")  # the run's order
    assert "10 maps, a plan on 10, common maps 9; 200 s of episodes; commit abcdef0" in text
    assert text.splitlines()[3] == tables_module().HEADER  # the work integrated: "energy"
    old = _doc()
    del old["energy_method"]  # a run from before the field sampled the power
    header = tables_module().table(old).splitlines()[0]
    assert "| energy, sampled [kJ] | energy, sampled per m [J/m] |" in header



def test_the_energy_columns_are_named_as_the_package_names_them() -> None:
    """bench/tables.py names the energy columns with the standard library alone; its names
    are those of `testbed.results.benchmark_tables.energy_label`, for every method."""
    from testbed.results.benchmark_tables import energy_label

    tables = tables_module()
    for method in ("integrated", "sampled", "mixed"):
        doc = {**_doc(), "energy_method": method}
        header = tables.table(doc).splitlines()[0]
        label = energy_label(doc)
        assert f"| {label} [kJ] | {label} per m [J/m] |" in header, method
        orbital = tables.orbital_table({**_orbital(0.07, 6, 1), "energy_method": method})
        assert f"| {label} [kJ] |" in orbital.splitlines()[0], method

def _orbital(k: float, planned: int, halted: int) -> dict:
    doc = _doc()
    doc["world"] = {"kind": "orbital", "rock_abundance": k, "detect_m": 1.5,
                    "sensing_range_m": 10.0}
    doc["plans_found"] = 8
    for name, s in doc["controllers"].items():
        won = planned if name == "gfs-guided" else 0
        s.update(planned={"n": 8, "successes": won, "success_ci95": [0.5, 0.9]},
                 unplanned={"n": 2, "halted": halted})
        s["ends"] = {"collision": 1, "halted": halted, "timeout, trapped": 1,
                     "success": won}
    doc["controllers"]["planner"] = {**doc["controllers"]["apf"],
                                     "planned": {"n": 8, "successes": 6,
                                                 "success_ci95": [0.4, 0.9]}}
    return doc


def test_orbital_runs_have_their_own_table_and_an_abundance_table(tmp_path) -> None:
    """An orbital run's table has success on the maps with a plan and halts on the rest;
    several runs in one block make one row each, by abundance."""
    tables = tables_module()
    text = tables.table(_orbital(0.07, 7, 2))
    assert text.splitlines()[0] == tables.ORBITAL_HEADER
    row = next(line for line in text.splitlines() if line.startswith("| gfs-guided"))
    assert row == ("| gfs-guided | 9/10 [0.60, 0.98] | 7/8 [0.50, 0.90] | - | 2/2 | 1 | 1 | 1 | "
                   "1.004 | 2.30 | 250 |")
    split = _orbital(0.07, 7, 2)
    split["controllers"]["gfs-guided"].update(tight={"n": 6, "successes": 5},
                                             roomy={"n": 2, "successes": 2})
    row = next(line for line in tables.table(split).splitlines()
               if line.startswith("| gfs-guided"))
    assert "| 7/8 [0.50, 0.90] | 5/6, 2/2 | 2/2 |" in row
    dirs = []
    for k, won in ((0.2, 3), (0.05, 8)):
        d = tmp_path / f"k{k}"
        d.mkdir()
        (d / "benchmark.json").write_text(json.dumps(_orbital(k, won, 1)))
        dirs.append(d)
    md = tmp_path / "B.md"
    md.write_text("<!-- table: k -->\n<!-- /table -->\n")
    runs = tables.parse_runs([f"k={dirs[0]},{dirs[1]}"])
    out, done = tables.rewrite(md.read_text(), runs)
    assert done == ["k"]
    lines = [line for line in out.splitlines() if line.startswith("| 0.")]
    assert lines == ["| 0.05 | 8/10 | gfs-guided | 8/8 [0.50, 0.90] | 1/2 | 1 | 1 | "
                     "6/8 [0.40, 0.90] | - |",
                     "| 0.2 | 8/10 | gfs-guided | 3/8 [0.50, 0.90] | 1/2 | 1 | 1 | "
                     "6/8 [0.40, 0.90] | - |"]
