"""CLI: ``python -m testbed.sweep``: success rates of a controller and the APF on generated maps."""

from __future__ import annotations

import sys

from testbed._cli import (
    CONTROLLER_HELP,
    ArgParser,
    add_generator_options,
    generator_spec,
    int_at_least,
    path_arg,
    progress_bar,
    run_cli,
)
from testbed.sim.physics import BACKENDS


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.sweep", description=__doc__)
    p.add_argument("--controller", default=None, help=CONTROLLER_HELP)
    p.add_argument("--maps", type=int_at_least(1), default=50, help="number of generated maps")
    p.add_argument("--seed", type=int_at_least(0), default=1000, help="seed of the first map")
    p.add_argument("--physics", choices=BACKENDS, default="mujoco")
    p.add_argument("--out", type=path_arg, required=True)
    add_generator_options(p)
    args = p.parse_args(argv)
    spec = generator_spec(p, args)

    def body() -> int:
        from testbed._io import prepare_out_dir
        from testbed.control.files import load_controller
        from testbed.results.sweep import sweep

        controller, source = load_controller(args.controller)
        prepare_out_dir(args.out)  # before the episodes, so a bad --out costs nothing
        bar = progress_bar(0, "episodes")

        def advance(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        sweep(controller, source, args.maps, args.seed, args.physics, args.out, spec,
              on_batch=advance)
        bar.close()
        print((args.out / "summary.md").read_text())
        print(f"wrote {args.out / 'summary.md'}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
