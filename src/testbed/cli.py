"""Shared CLI plumbing: one-line errors with exit status 2, never a traceback."""

from __future__ import annotations

import sys
from collections.abc import Callable

from testbed.errors import TestbedError

EXIT_USAGE = 2  # exit status for bad input, as argparse uses


def run_cli(body: Callable[[], int]) -> int:
    """Run a CLI body, turning expected failures into one line on stderr and exit status 2.

    Args:
        body: The CLI's work; returns its exit status.

    Returns:
        The exit status.
    """
    try:
        return body()
    except TestbedError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
