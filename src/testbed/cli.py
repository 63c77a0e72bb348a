"""Shared CLI plumbing: one-line errors with exit status 2, never a traceback."""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from testbed.errors import OutputError, TestbedError

EXIT_USAGE = 2  # exit status for bad input, as argparse uses


class ArgParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit status 2)."""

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


def prepare_out_dir(path: Path) -> Path:
    """Create an output directory (and its parents) and check that it is writable.

    Raises:
        OutputError: If it is a file, cannot be created, or cannot be written.
    """
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: output directory is an existing file")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the output directory "
                          f"({exc.strerror or exc})") from None
    return path


def prepare_out_file(path: Path, suffixes: tuple[str, ...]) -> Path:
    """Check an output file's name and make its directory (see :func:`prepare_out_dir`).

    Raises:
        OutputError: For a directory, a suffix not in ``suffixes``, or an unwritable place.
    """
    if path.is_dir():
        raise OutputError(f"{path}: output file is an existing directory")
    if path.suffix.lower() not in suffixes:
        raise OutputError(f"{path}: output file must end in {' or '.join(suffixes)}")
    prepare_out_dir(path.parent if str(path.parent) else Path(os.curdir))
    return path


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
