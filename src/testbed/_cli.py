"""What the commands share: one-line errors with exit status 2, argument types, options.

Light on purpose: a command imports this, parses its arguments and only then imports the
library (MuJoCo, SciPy), so that ``--help`` and a usage error come back at once.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from testbed import _repo
from testbed.errors import TestbedError
from testbed.scenario.spec import GeneratorSpec

EXIT_USAGE = 2  # exit status for bad input, as argparse uses


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help that shows each option's default (where its text does not say it already), and
    the example below the options as written."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (not action.option_strings or action.required or "default" in text
                or default is None or default is False or default is argparse.SUPPRESS
                or (isinstance(default, (list, tuple)) and not default)):
            return text
        return f"{text} (default: %(default)s)" if text else "default: %(default)s"


class ArgParser(argparse.ArgumentParser):
    """An ArgumentParser for the commands: a one-line description, one example, every
    option's default in its help, and usage errors as one line on stderr (exit status 2)."""

    def __init__(self, prog: str, description: str, example: str | None = None,
                 **kwargs) -> None:  # noqa: ANN003
        super().__init__(prog=prog, description=description,
                         epilog=None if example is None else f"example:\n  {example}",
                         formatter_class=HelpFormatter, **kwargs)

    def error(self, message: str) -> NoReturn:
        """Print one line naming the problem and exit with status 2."""
        self.exit(EXIT_USAGE, f"error: {self.prog}: {message} (see --help)\n")


def int_at_least(low: int) -> Callable[[str], int]:
    """An argparse type: an integer >= low."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low}, got {value}")
        return value
    parse.__name__ = f"integer >= {low}"
    return parse


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def fraction(text: str) -> float:
    """An argparse type: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a fraction in [0, 1], got {text}")
    return value


def path_arg(text: str) -> Path:
    """An argparse type: a non-empty file or directory path ("" would mean the current
    directory, which no one means to write into by accident)."""
    if not text.strip() or "\0" in text:
        raise argparse.ArgumentTypeError(f"{text!r} is not a path")
    return Path(text)


path_arg.__name__ = "path"


def finite_float(text: str) -> float:
    """An argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def run_cli(body: Callable[[], int]) -> int:
    """Run a CLI body, turning expected failures into one line on stderr and exit status 2.

    Besides TestbedError, file-system errors (a full disk, a permission) and running out of
    memory are reported in one line.

    Args:
        body: The CLI's work; returns its exit status.

    Returns:
        The exit status.
    """
    try:
        return body()
    except TestbedError as exc:
        print(f"error: {exc}", file=sys.stderr)
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
    except MemoryError as exc:
        print(f"error: out of memory ({exc or 'the input is too large'})", file=sys.stderr)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    return EXIT_USAGE


def scenario_argument(item: str) -> Path:
    """A scenario given on a command line: a file path, or the name of a file in scenarios/
    (``train-1``)."""
    return _repo.scenario_path(str(path_arg(item)))


CONTROLLER_HELP = ("a controller JSON file, a built-in (apf, gfs-reactive, gfs-guided), or a "
                   "factory that returns one, module.path:NAME or file.py:NAME (default: the "
                   "best controller shipped in models/)")
SCENARIO_HELP = ("scenario TOML files or names in scenarios/ (several after one --scenario, "
                 "and --scenario may repeat)")


def add_scenario_option(p: argparse.ArgumentParser, what: str, **kwargs) -> None:  # noqa: ANN003
    """``--scenario S [S ...]``, repeatable, as every command takes it (``what`` ends its
    help: the default, or what the scenarios are for)."""
    p.add_argument("--scenario", type=scenario_argument, nargs="+", action="extend",
                   metavar="S", help=f"{SCENARIO_HELP}; {what}", **kwargs)
FAULT_HELP = ("inject a fault: distance-noise=SIGMA_M, angle-noise=SIGMA_DEG, dead-robot, "
              "stuck-command or delay=STEPS (testbed.episodes.faults)")


def fault_arg(text: str):  # noqa: ANN201
    """A ``--fault KIND[=VALUE]`` (a `testbed.episodes.faults.Fault`)."""
    from testbed.episodes.faults import Fault

    try:
        return Fault.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_fault_options(p: argparse.ArgumentParser, seed: bool = True) -> None:
    """``--fault`` (and ``--fault-seed``, the seed of its draws)."""
    p.add_argument("--fault", type=fault_arg, default=None, metavar="KIND[=VALUE]",
                   help=FAULT_HELP)
    if seed:
        p.add_argument("--fault-seed", type=int_at_least(0), default=0,
                       help="seed of the fault's draws: which robot, when, the noise "
                            "(default 0)")


# the options for the GeneratorSpec fields: --<field with dashes>
_GENERATOR_HELP = {
    "size_m": "side of the square map [m]",
    "resolution_m": "grid spacing [m]",
    "hurst": "fBm Hurst exponent, in (0, 1)",
    "relief_m": "fBm peak-to-peak relief over the map [m]",
    "cutoff_m": "shortest fBm wavelength [m]",
    "min_distance_m": "smallest start-to-target distance of the team's centre [m]",
    "margin_m": "smallest distance of the team's centre from the map edge [m]",
    "clearance_m": "smallest robot-to-obstacle distance at the start and target [m]",
    "max_time_s": "episode time limit [s]",
    "max_tries": "draws per scenario before giving up",
}


def add_generator_options(p: argparse.ArgumentParser) -> None:
    """Add an option for every `GeneratorSpec` field (``--size-m``, ..., ``--unblocked``)."""
    g = p.add_argument_group("generated maps", "how scenarios are drawn (defaults: a 100 m "
                             "map of moderate relief; the benchmark's and the training's maps "
                             "vary these per map)")
    d = GeneratorSpec()
    for name, what in _GENERATOR_HELP.items():
        default = getattr(d, name)
        count = isinstance(default, int)
        flags = ["--" + name.replace("_", "-")]
        if name == "size_m":  # one name for a map's side in every command
            flags.insert(0, "--map-size")
        g.add_argument(*flags, dest=f"gen_{name}", default=default,
                       type=int_at_least(1) if count else finite_float,
                       metavar="N" if count else "X",
                       help=f"{what} (default {default:g})")
    g.add_argument("--unblocked", dest="gen_unblocked", action="store_true",
                   help="also accept scenarios where driving straight does not collide")
    g.add_argument("--turns-deg", dest="gen_turns_deg", type=finite_float, nargs="+",
                   default=(), metavar="DEG",
                   help="turn the team by one of these between start and target (default: "
                        "each yaw drawn on its own)")
    g.add_argument("--team", dest="gen_team", type=path_arg, default=None, metavar="SCENARIO",
                   help="this scenario file's team: its box and its robots' places on it "
                        "(default: four robots on the corners of a 2 m square)")


def generator_spec(p: argparse.ArgumentParser, args: argparse.Namespace) -> GeneratorSpec:
    """The `GeneratorSpec` of options added by `add_generator_options`; a bad one is a usage
    error (one line, exit status 2)."""
    team = {}
    if args.gen_team is not None:
        from testbed.scenario.generate import TeamShape
        from testbed.sim.world import load_world

        try:
            team = TeamShape.of(load_world(args.gen_team)).__dict__
        except TestbedError as exc:
            p.error(f"--team: {exc}")
    try:
        return GeneratorSpec(**{name: getattr(args, f"gen_{name}") for name in _GENERATOR_HELP},
                             blocked=not args.gen_unblocked,
                             turns_deg=tuple(args.gen_turns_deg), **team)
    except ValueError as exc:
        p.error(f"generated maps: {exc}")


def progress_bar(total: int, unit: str):
    """A progress bar on stderr (shown after a second, so that quick runs print nothing)."""
    from tqdm import tqdm

    return tqdm(total=total, unit=unit.rstrip("s") or unit, desc=unit, dynamic_ncols=True,
                file=sys.stderr, delay=1.0)
