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
ORBITAL_HEADER = ("| controller | success [95% CI] | with a plan [95% CI] | tight, roomy | "
                  "halted, no plan | collision | timeout | tilt over | path / oracle (median) | "
                  "energy [kJ] | internal force p95 [N] |")
HEADER = ("| controller | success [95% CI] | reached | collision | timeout | tilt over | "
          "path / plan (median, p90) | common | energy [kJ] | energy per m [J/m] | "
          "internal force p95 [N] |")


def _head(base: str, doc: dict) -> list[str]:
    """A table's header and rule lines, its energy columns named as the run measured them:
    "energy" where it integrated the work every physics step, "energy, sampled" for a run
    from before (as `testbed.results.benchmark_tables.energy_label` names them; this script
    needs only the standard library)."""
    method = doc.get("energy_method", "sampled")
    header = base if method == "integrated" else base.replace("| energy ", f"| energy, {method} ")
    return [header, "| " + " | ".join("---" for _ in base.split("|")[1:-1]) + " |"]


def _num(v: float | None, fmt: str) -> str:
    """A number, or "-" for none (JSON's null, NaN)."""
    return "-" if v is None or v != v else format(v, fmt)


def _kj(v: float | None) -> float | None:
    return None if v is None else v / 1e3


def _split(s: dict) -> tuple[str, str]:
    """The success on maps with a plan, with its interval, and the halts on those without."""
    on, off = s.get("planned"), s.get("unplanned")
    if on is None or off is None:
        return "-", "-"
    low, high = on["success_ci95"]
    return f"{on['successes']}/{on['n']} [{low:.2f}, {high:.2f}]", f"{off['halted']}/{off['n']}"


def _room(s: dict) -> str:
    """The success on the maps with a tight plan and on those with a roomy one ("-" for a run
    from before the split, `testbed.results.benchmark_tables.tight_maps`)."""
    if "tight" not in s:
        return "-"
    return ", ".join(f"{s[k]['successes']}/{s[k]['n']}" for k in ("tight", "roomy"))


def _ended(s: dict, *kinds: str) -> int:
    return sum(v for k, v in s["ends"].items() if k.startswith(kinds))


def orbital_table(doc: dict) -> str:
    """The Markdown table of one orbital-world benchmark.json: success over all maps, over
    those with a plan on the truth and over its tight and roomy ones, halts on those without,
    and the medians over successes."""
    lines = _head(ORBITAL_HEADER, doc)
    for name in _order(doc):
        s = doc["controllers"][name]
        low, high = s["success_ci95"]
        planned, halted = _split(s)
        lines.append(
            f"| {name} | {s['successes']}/{s['n']} [{low:.2f}, {high:.2f}] | {planned} | "
            f"{_room(s)} | {halted} | {_ended(s, 'collision', 'out_of_map')} | "
            f"{_ended(s, 'timeout')} | "
            f"{round(s['tilt_violation_rate'] * s['n'])} | "
            f"{_num(s['ratio_to_planner_median'], '.3f')} | "
            f"{_num(_kj(s['energy_j_median']), '.2f')} | "
            f"{_num(s.get('internal_force_p95_n_median'), '.0f')} |")
    return "\n".join(lines) + "\n" + _footer(doc)


def abundance_table(docs: list[dict]) -> str:
    """One row per orbital run (a rock abundance): the maps with a plan on the truth, and the
    first controller's, the oracle's and the blind tracker's success on them."""
    head = ("| rock abundance k | maps with a plan | controller | success with a plan "
            "[95% CI] | halted, no plan | collision | timeout | oracle | planner-prior |")
    lines = [head, "| " + " | ".join("---" for _ in head.split("|")[1:-1]) + " |"]
    for doc in sorted(docs, key=lambda d: d["world"]["rock_abundance"]):
        name = _order(doc)[0]
        s = doc["controllers"][name]
        planned, halted = _split(s)
        oracle, blind = (doc["controllers"].get(n) for n in ("planner", "planner-prior"))
        lines.append(
            f"| {doc['world']['rock_abundance']:g} | {doc['plans_found']}/{doc['maps']} | "
            f"{name} | {planned} | {halted} | {_ended(s, 'collision', 'out_of_map')} | "
            f"{_ended(s, 'timeout')} | "
            f"{'-' if oracle is None else _split(oracle)[0]} | "
            f"{'-' if blind is None else _split(blind)[0]} |")
    commits = sorted({d["provenance"]["commit"][:7] for d in docs})
    wall = sum(_wall(d) for d in docs)
    return "\n".join(lines) + (f"\n\n{wall:,.0f} s of episodes; commit "
                               f"{', '.join(commits)}, {docs[0]['provenance']['cpu']}.\n")


def _order(doc: dict) -> list[str]:
    """The controllers in the run's order, then the planner rows."""
    first = [n for n, _ in doc.get("settings", {}).get("controllers", [])]
    names = [n for n in first if n in doc["controllers"]]
    return [*names, *sorted(set(doc["controllers"]) - set(names))]


def _wall(doc: dict) -> float:
    """The run's wall time of episodes, every controller's, in [s]."""
    return sum(s["wall_s"] for s in doc["controllers"].values())


def _footer(doc: dict) -> str:
    prov = doc["provenance"]
    wall = _wall(doc)
    return (f"\n{doc['maps']} maps, a plan on {doc['plans_found']}, common maps "
            f"{doc['common']['maps']}; {wall:,.0f} s of episodes; commit {prov['commit'][:7]}, "
            f"{prov['cpu']}.\n")


def table(doc: dict) -> str:
    """The Markdown table of one benchmark.json (`orbital_table` for an orbital world's)."""
    if doc.get("world", {}).get("kind") == "orbital" and "planned" in next(
            iter(doc["controllers"].values()), {}):
        return orbital_table(doc)
    lines = _head(HEADER, doc)
    for name in _order(doc):
        s = doc["controllers"][name]
        low, high = s["success_ci95"]
        lines.append(
            f"| {name} | {s['successes']}/{s['n']} [{low:.2f}, {high:.2f}] | {s['reached']} | "
            f"{_ended(s, 'collision', 'out_of_map')} | {_ended(s, 'timeout')} | "
            f"{round(s['tilt_violation_rate'] * s['n'])} | "
            f"{_num(s['ratio_to_planner_median'], '.3f')}, "
            f"{_num(s['ratio_to_planner_p90'], '.3f')} | {_num(doc['common'][name], '.3f')} | "
            f"{_num(_kj(s['energy_j_median']), '.2f')} | "
            f"{_num(s.get('energy_per_m_j_median'), '.0f')} | "
            f"{_num(s.get('internal_force_p95_n_median'), '.0f')} |")
    return "\n".join(lines) + "\n" + _footer(doc)


def rewrite(text: str, runs: dict[str, Path]) -> tuple[str, list[str]]:
    """The file's text with each named block rewritten from its run; the names written."""
    done = []

    def swap(m: re.Match) -> str:
        name = m["name"]
        if name not in runs:
            return m.group(0)
        docs = [json.loads((d / "benchmark.json").read_text()) for d in runs[name]]
        done.append(name)
        body = abundance_table(docs) if len(docs) > 1 else table(docs[0])
        return m.group(1) + body + m.group(4)

    return BLOCK.sub(swap, text), done


def parse_runs(items: list[str]) -> dict[str, list[Path]]:
    """NAME=DIR pairs, each DIR holding a benchmark.json (NAME=DIR,DIR,...: several orbital
    runs, one a rock abundance, for `abundance_table`)."""
    runs = {}
    for item in items:
        name, sep, where = item.partition("=")
        dirs = [Path(w) for w in where.split(",")]
        if not sep or not all((d / "benchmark.json").is_file() for d in dirs):
            raise SystemExit(f"error: --run {item!r}: not NAME=DIR[,DIR...] with "
                             f"DIR/benchmark.json")
        runs[name] = dirs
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
