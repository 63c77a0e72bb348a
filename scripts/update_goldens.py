"""Record the shipped controller's golden episodes on the paper's scenarios (MuJoCo).

Run after shipping a new controller or moving the lock: ``python scripts/update_goldens.py``
(about a minute). It writes tests/golden/episodes.json, which tests/test_regression.py
checks against: each scenario's early and final record, the spread of 16 episodes whose start
pose moved by 1e-9, the tolerances made from it (testbed.regression), the package versions,
and, where this CPU has AVX-512, how far the same episodes land with NumPy's AVX-512 kernels
switched off (as on a machine without them) against those tolerances.

``--check`` prints the deviations of the episodes run here from the stored goldens instead
of writing anything (exit status 1 if some value is outside its tolerance).

``--behaviour`` writes tests/golden/behaviour.json instead (half a minute), which
tests/results/test_behaviour.py checks under any package versions: each shipped controller's
(reactive and guided) end reason, verdict and path ratio on every paper scenario, with the
controller files' hashes, the package versions and the commit it was made at. Run it after
changing a shipped controller, the planner, the episode runner or the metrics on purpose.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from testbed._repo import (
    PAPER_SCENARIOS,
    file_sha256,
    git_commit,
    models_dir,
    package_versions,
    portable,
    scenarios_dir,
)
from testbed.control.files import load_controller, reactive_controller_path
from testbed.episodes.runner import run_episode, run_episodes
from testbed.results.regression import (
    BEHAVIOUR_CONTROLLERS,
    BEHAVIOUR_REL_TOL,
    EARLY_MARGIN,
    FINAL_MARGIN,
    N_PERTURBED,
    PERTURBATION_M,
    behaviour_record,
    compare_early,
    compare_final,
    golden,
    headroom,
    load_goldens,
    record,
    with_version_note,
)
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world

OUT = Path(__file__).resolve().parents[1] / "tests" / "golden" / "episodes.json"
BEHAVIOUR_OUT = OUT.parent / "behaviour.json"
NO_AVX512 = {"NPY_DISABLE_CPU_FEATURES": "X86_V4"}  # NumPy's AVX-512 kernels off


def _records() -> dict:
    """This process's record of every scenario's episode."""
    controller, _ = load_controller(str(reactive_controller_path()))
    out = {}
    for name in PAPER_SCENARIOS:
        world = build_world(load_scenario(scenarios_dir() / f"{name}.toml"))
        out[name] = record(run_episode(world, controller, "mujoco"), world)
    return out


def _problems(records: dict, goldens: dict) -> list[str]:
    out = []
    for name, rec in records.items():
        gold = goldens["scenarios"][name]
        out += compare_early(rec["early"], gold, name) + compare_final(rec["final"], gold, name)
    return out


def _headroom(records: dict, goldens: dict) -> dict:
    """Each scenario's largest deviation / tolerance, early and final (1 is the limit)."""
    return {name: headroom(rec, goldens["scenarios"][name]) for name, rec in records.items()}


def _records_elsewhere(env: dict[str, str]) -> dict | None:
    """The records of a subprocess with the given environment (None if it cannot run)."""
    cmd = [sys.executable, __file__, "--records"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **env})
    if proc.returncode != 0:
        print(proc.stderr.strip().splitlines()[-1:], file=sys.stderr)
        return None
    return json.loads(proc.stdout)


def _has_avx512() -> bool:
    from numpy._core._multiarray_umath import __cpu_features__

    return bool(__cpu_features__.get("AVX512_SKX"))


def write() -> None:
    """Write the golden file."""
    path = reactive_controller_path()
    if path is None:
        raise SystemExit("no trained controller in models/")
    controller, _ = load_controller(str(path))
    doc = {
        "controller_sha256": file_sha256(path),
        "versions": package_versions(),
        "how": {"perturbation_m_rad": PERTURBATION_M, "perturbed_runs": N_PERTURBED,
                "early_margin": EARLY_MARGIN, "final_margin": FINAL_MARGIN,
                "made_by": "python scripts/update_goldens.py"},
        "scenarios": {},
    }
    for name in PAPER_SCENARIOS:
        world = build_world(load_scenario(scenarios_dir() / f"{name}.toml"))
        doc["scenarios"][name] = golden(world, controller)
        g = doc["scenarios"][name]
        ends = "; ".join(
            f"{k} x{v['count']}" + ("" if v["spread"] is None else
                                   f" (final positions within {v['spread']['final_position_m']:.3f}"
                                   f" m, centre {v['spread']['end_centre_m']:.3f} m)")
            for k, v in g["outcomes"].items())
        print(f"{name}: {g['final']['reason']} at {g['final']['time_s']:.1f} s; early spread "
              + ", ".join(f"{t} s {v:.2g} m" for t, v in g["spread"]["early"]["robot_pos_m"]
                          .items()) + f"; ends: {ends}", flush=True)
    if _has_avx512():
        other = _records_elsewhere(NO_AVX512)
        if other is not None:
            doc["check_without_avx512"] = {
                "env": NO_AVX512, "deviation_over_tolerance": _headroom(other, doc),
                "problems": _problems(other, doc)}
            print("without AVX-512:", json.dumps(doc["check_without_avx512"], indent=1))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {OUT}")


def write_behaviour() -> None:
    """Write the behavioural expectations (every shipped controller on every paper scenario,
    one MuJoCo episode each)."""
    worlds = [build_world(load_scenario(scenarios_dir() / f"{name}.toml"))
              for name in PAPER_SCENARIOS]
    doc = {"versions": package_versions(), "commit": git_commit(),
           "made_by": "python scripts/update_goldens.py --behaviour",
           "path_ratio_rel_tol": BEHAVIOUR_REL_TOL, "controllers": {}}
    for label, file in BEHAVIOUR_CONTROLLERS.items():
        path = models_dir() / file
        controller, _ = load_controller(str(path))
        # run as tests/conftest.py runs them: the reactive one by one, the guided in a batch
        results = ([run_episode(w, controller, "mujoco") for w in worlds] if label == "reactive"
                   else run_episodes(worlds, controller, "mujoco"))
        scenarios = {w.scenario.name: behaviour_record(r, w)
                     for w, r in zip(worlds, results, strict=True)}
        doc["controllers"][label] = {"file": portable(path), "sha256": file_sha256(path),
                                     "scenarios": scenarios}
        for name, rec in scenarios.items():
            print(f"{label} {name}: {rec['reason']}, meets the paper {rec['verdict']}, path "
                  f"ratio {rec['path_ratio']:.4f}", flush=True)
    BEHAVIOUR_OUT.parent.mkdir(parents=True, exist_ok=True)
    BEHAVIOUR_OUT.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {BEHAVIOUR_OUT}")


def main() -> None:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="compare with the stored goldens")
    p.add_argument("--behaviour", action="store_true",
                   help="write tests/golden/behaviour.json instead of the goldens")
    p.add_argument("--records", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.behaviour:
        write_behaviour()
        return
    if args.records:
        json.dump(_records(), sys.stdout)
        return
    if args.check:
        goldens = load_goldens(OUT)
        records = _records()
        print(json.dumps(_headroom(records, goldens), indent=1))
        problems = with_version_note(_problems(records, goldens), goldens)
        print("\n".join(problems) or "all within tolerance")
        raise SystemExit(1 if problems else 0)
    write()


if __name__ == "__main__":
    main()
