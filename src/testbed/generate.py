"""CLI: ``python -m testbed.generate``: write generated scenarios as scenario files."""

from __future__ import annotations

import sys

from testbed._cli import (
    ArgParser,
    add_generator_options,
    generator_spec,
    int_at_least,
    path_arg,
    run_cli,
)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.generate",
                  description="Write generated scenarios (fBm maps, random solvable team "
                              "poses) as scenario files, e.g. for train or evaluate.",
                  example="python -m testbed.generate --seed 2000 --maps 5 --map-size 60 "
                          "--out runs/maps")
    p.add_argument("--seed", type=int_at_least(0), default=2000, help="seed of the first map")
    p.add_argument("--maps", "--count", dest="count", type=int_at_least(1), default=1,
                   help="number of scenarios (seeds from --seed on)")
    p.add_argument("--out", type=path_arg, required=True, help="output directory")
    add_generator_options(p)
    args = p.parse_args(argv)
    spec = generator_spec(p, args)

    def body() -> int:
        from testbed.scenario.generate import write_scenarios

        for path in write_scenarios(args.seed, args.count, args.out, spec):
            print(f"wrote {path}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
