"""Move the locked versions: re-lock, re-run the goldens and the paper table, print what moved.

    python scripts/upgrade.py                        # every package to its newest release
    python scripts/upgrade.py --package mujoco       # only these (and what they need)
    python scripts/upgrade.py --package mujoco --apply
    python scripts/upgrade.py --lock-only            # re-lock at the same versions (after
                                                     # editing pyproject.toml's dependencies)

Without ``--apply`` nothing in the repository changes: the candidate lock and its virtual
environment go to ``runs/upgrade/`` (``--work``). The script prints the versions that moved,
then runs ``scripts/update_goldens.py --check`` and ``scripts/paper_table.py`` under the
candidate versions, and the paper table under the locked ones, and prints both side by side.

``--apply`` then writes the candidate lock to requirements.lock and reinstalls .venv from it
(``bash scripts/setup.sh``). A new version of a package that decides results (mujoco, numpy,
scipy, scikit-fuzzy, deap) moves the episodes, so the shipped controller must be retrained
and the goldens and BENCHMARKS.md remade with it; the script prints those steps, and
tests/test_regression.py fails until they are done (the lock, the goldens and
models/controller.json must name the same versions).

It needs ``uv`` (``pip install uv``; the script installs it into ``--work`` if it is missing).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

from testbed._repo import RESULT_PACKAGES

REPO = Path(__file__).resolve().parents[1]
LOCK = REPO / "requirements.lock"
EXTRAS = ("test", "ray", "render", "mutation", "envs")
# the platform the lock is made for (CI and the development machines)
TARGET = ("--python-version", "3.11", "--python-platform", "x86_64-manylinux_2_28")
COMPILE_COMMAND = "python scripts/upgrade.py --lock-only"


def _run(cmd: list[str], **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, check=True, text=True, **kwargs)


def _uv(work: Path) -> str:
    found = shutil.which("uv")
    if found:
        return found
    tools = work / "tools"
    if not (tools / "bin" / "uv").exists():
        _run([sys.executable, "-m", "venv", str(tools)])
        _run([str(tools / "bin" / "python"), "-m", "pip", "install", "-q", "uv"])
    return str(tools / "bin" / "uv")


def compile_lock(uv: str, out: Path, packages: list[str] | None) -> None:
    """uv pip compile pyproject.toml into ``out``, keeping its versions unless upgraded
    (``packages`` None: no upgrade; empty: every package; else those)."""
    cmd = [uv, "pip", "compile", str(REPO / "pyproject.toml"), "-q", "-o", str(out),
           "--generate-hashes", "--custom-compile-command", COMPILE_COMMAND, *TARGET]
    for extra in EXTRAS:
        cmd += ["--extra", extra]
    if packages == []:
        cmd.append("--upgrade")
    for name in packages or []:
        cmd += ["--upgrade-package", name]
    _run(cmd, cwd=REPO)


def pins(lock: Path) -> dict[str, str]:
    """Package -> version of a lock file."""
    out = {}
    for line in lock.read_text().splitlines():
        name, sep, version = line.partition("==")
        if sep and not line.startswith((" ", "#")):
            out[name.strip().lower()] = version.split()[0].rstrip("\\").strip()
    return out


def _venv(work: Path, lock: Path) -> Path:
    env = work / "venv"
    if env.exists():
        shutil.rmtree(env)
    _run([sys.executable, "-m", "venv", str(env)])
    py = env / "bin" / "python"
    _run([str(py), "-m", "pip", "install", "-q", "--require-hashes", "--no-deps", "-r",
          str(lock)])
    _run([str(py), "-m", "pip", "install", "-q", "--no-deps", "-e", str(REPO)])
    return py


def _table(python: str) -> dict:
    out = _run([python, str(REPO / "scripts" / "paper_table.py")], capture_output=True)
    return json.loads(out.stdout)


def _print_tables(old: dict, new: dict) -> None:
    keys = list(next(iter(old.values())))
    print("\npaper table, locked -> candidate (changed values marked *):")
    for name in old:
        cells = []
        for k in keys:
            a, b = old[name][k], new.get(name, {}).get(k)
            cells.append(f"{k} {a}" if a == b else f"{k} {a} -> {b} *")
        print(f"  {name}: " + "; ".join(cells))


def main() -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--package", action="append", default=None, metavar="NAME",
                   help="upgrade only this package (repeatable; default: all)")
    p.add_argument("--lock-only", action="store_true",
                   help="re-lock requirements.lock at its versions and stop")
    p.add_argument("--apply", action="store_true",
                   help="write the candidate lock and reinstall .venv from it")
    p.add_argument("--work", type=Path, default=REPO / "runs" / "upgrade")
    args = p.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    uv = _uv(args.work)
    if args.lock_only:
        compile_lock(uv, LOCK, None)
        print(f"wrote {LOCK}")
        return 0
    candidate = args.work / "requirements.lock"
    shutil.copyfile(LOCK, candidate)  # uv keeps the versions of the file it writes to
    compile_lock(uv, candidate, args.package or [])
    before, after = pins(LOCK), pins(candidate)
    moved = {k: (before.get(k), after.get(k)) for k in sorted(set(before) | set(after))
             if before.get(k) != after.get(k)}
    if not moved:
        print("nothing to upgrade: the candidate lock has the locked versions")
        return 0
    print("versions that move (locked -> candidate):")
    for name, (a, b) in moved.items():
        print(f"  {name}: {a or '-'} -> {b or '-'}")
    py = _venv(args.work, candidate)
    print("\ngoldens under the candidate versions (scripts/update_goldens.py --check):")
    check = subprocess.run([str(py), str(REPO / "scripts" / "update_goldens.py"), "--check"],
                           text=True, capture_output=True)
    print(check.stdout.strip() or check.stderr.strip())
    _print_tables(_table(sys.executable), _table(str(py)))
    if not args.apply:
        print(f"\ncandidate lock: {candidate} (nothing in the repository changed; --apply "
              "writes it)")
        return 0
    shutil.copyfile(candidate, LOCK)
    _run(["bash", str(REPO / "scripts" / "setup.sh")])
    if set(moved) & set(RESULT_PACKAGES):
        print("\nwrote requirements.lock; a package that decides results moved, so also:\n"
              "  .venv/bin/python -m testbed.train --out runs/retrain\n"
              "  cp runs/retrain/controller.json runs/retrain/*.fis "
              "runs/retrain/training_curve.png models/\n"
              "  .venv/bin/python scripts/update_goldens.py\n"
              "  and remeasure the tables of BENCHMARKS.md and README.md")
    else:
        print("\nwrote requirements.lock; no package that decides results moved, so the "
              "controller and the goldens stay valid")
    return 0


if __name__ == "__main__":
    sys.exit(main())
