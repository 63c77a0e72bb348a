"""Write BENCHMARKS.md's many-map tables from the runs' benchmark.json, rather than by hand.

Run: ``python bench/tables.py --file BENCHMARKS.md --run known-dev=runs/known-dev [...]``
(or ``python bench/run_all.py --write BENCHMARKS.md --run NAME=DIR``). Every block of the file
between ``<!-- table: NAME -->`` and ``<!-- /table -->`` whose NAME is given a run is
replaced by that run's table: one row per controller (success with its 95 % Wilson interval,
reached, collisions, timeouts, tilt over the limit, path over the yardstick plan, the
common-map median, and the medians over successes of energy, energy per metre and the
internal force's 95th percentile) and a line with its maps, wall time, commit and CPU.
Blocks without a run are left as they are.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

BLOCK = re.compile(r"(<!-- table: (?P<name>[\w.-]+) -->\n)(?P<body>.*?)(<!-- /table -->)",
                   re.DOTALL)
HEADER = ("| controller | success [95% CI] | reached | collision | timeout | tilt over | "
          "path / plan (median, p90) | common | energy [kJ] | energy per m [J/m] | "
          "internal force p95 [N] |")


def _num(v: float | None, fmt: str) -> str:
    """A number, or "-" for none (JSON's null, NaN)."""
    return "-" if v is None or v != v else format(v, fmt)


def _kj(v: float | None) -> float | None:
    return None if v is None else v / 1e3


def table(doc: dict) -> str:
    """The Markdown table of one benchmark.json."""
    lines = [HEADER, "| " + " | ".join("---" for _ in HEADER.split("|")[1:-1]) + " |"]
    n_common = doc["common"]["maps"]
    first = [n for n, _ in doc.get("settings", {}).get("controllers", [])]
    names = [n for n in first if n in doc["controllers"]]
    for name in [*names, *sorted(set(doc["controllers"]) - set(names))]:  # the run's order
        s = doc["controllers"][name]
        low, high = s["success_ci95"]
        ends = s["ends"]
        lines.append(
            f"| {name} | {s['successes']}/{s['n']} [{low:.2f}, {high:.2f}] | {s['reached']} | "
            f"{sum(v for k, v in ends.items() if k.startswith(('collision', 'out_of_map')))} | "
            f"{sum(v for k, v in ends.items() if k.startswith('timeout'))} | "
            f"{round(s['tilt_violation_rate'] * s['n'])} | "
            f"{_num(s['ratio_to_planner_median'], '.3f')}, "
            f"{_num(s['ratio_to_planner_p90'], '.3f')} | {_num(doc['common'][name], '.3f')} | "
            f"{_num(_kj(s['energy_j_median']), '.2f')} | "
            f"{_num(s.get('energy_per_m_j_median'), '.0f')} | "
            f"{_num(s.get('internal_force_p95_n_median'), '.0f')} |")
    prov = doc["provenance"]
    wall = sum(s["wall_s"] for s in doc["controllers"].values())
    lines += ["", f"{doc['maps']} maps, a plan on {doc['plans_found']}, common maps "
              f"{n_common}; {wall:,.0f} s of episodes; commit {prov['commit'][:7]}, "
              f"{prov['cpu']}."]
    return "\n".join(lines) + "\n"


def rewrite(text: str, runs: dict[str, Path]) -> tuple[str, list[str]]:
    """The file's text with each named block rewritten from its run; the names written."""
    done = []

    def swap(m: re.Match) -> str:
        name = m["name"]
        if name not in runs:
            return m.group(0)
        doc = json.loads((runs[name] / "benchmark.json").read_text())
        done.append(name)
        return m.group(1) + table(doc) + m.group(4)

    return BLOCK.sub(swap, text), done


def parse_runs(items: list[str]) -> dict[str, Path]:
    """NAME=DIR pairs, each DIR holding a benchmark.json."""
    runs = {}
    for item in items:
        name, sep, where = item.partition("=")
        if not sep or not (Path(where) / "benchmark.json").is_file():
            raise SystemExit(f"error: --run {item!r}: not NAME=DIR with DIR/benchmark.json")
        runs[name] = Path(where)
    return runs


def main() -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--file", type=Path, default=Path("BENCHMARKS.md"))
    p.add_argument("--run", action="append", default=[], metavar="NAME=DIR")
    args = p.parse_args()
    runs = parse_runs(args.run)
    text, done = rewrite(args.file.read_text(), runs)
    missing = sorted(set(runs) - set(done))
    if missing:
        print(f"error: no block <!-- table: {missing[0]} --> in {args.file}", file=sys.stderr)
        return 2
    args.file.write_text(text)
    print(f"wrote {', '.join(done)} in {args.file}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
