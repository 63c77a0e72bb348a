"""Every exception class: a user-facing problem is a TestbedError with a one-line message."""

from __future__ import annotations

import math
from pathlib import Path


class TestbedError(Exception):
    """Base class of the errors that CLIs report in one line with exit status 2."""

    __test__ = False  # not a pytest test class, despite the name


class ScenarioError(TestbedError):
    """A scenario file is malformed or inconsistent."""


class TerrainError(TestbedError):
    """A terrain source (array file, DEM) is missing, unreadable or invalid."""


class ControllerFileError(TestbedError):
    """A controller file is missing, unreadable or invalid."""


class OutputError(TestbedError):
    """An output path cannot be created or written."""


class FISFileError(TestbedError):
    """A malformed or unsupported ``.fis`` file."""


class CheckpointError(TestbedError):
    """A checkpoint is missing, unreadable, corrupt or does not match the requested run."""


class RunError(TestbedError):
    """A run directory cannot be used (missing for --resume, or settings differ)."""


class SettingError(TestbedError):
    """A training option has a bad value."""


class ExecutorError(TestbedError):
    """An executor cannot be created or used (e.g. an optional backend is not installed)."""


class RenderError(TestbedError):
    """Headless rendering is not possible here, or its inputs are wrong."""


class HistoryError(TestbedError):
    """A stored history cannot be replayed on this scenario."""


def finite_number(value: object) -> float | None:
    """A value read from a file as a finite float, or None if it is not a real number (a bool,
    a string, NaN, an infinity, or an integer too large for a float)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def read_text_file(path: Path, error: type[TestbedError], what: str, hint: str = "") -> str:
    """A text file's contents, or `error` with one line naming the problem.

    Args:
        path: The file.
        error: The TestbedError subclass to raise.
        what: What the file is, for the message ("scenario file").
        hint: Appended to the not-found message.
    """
    try:
        return path.read_text(encoding="utf-8-sig")  # a byte-order mark is dropped
    except FileNotFoundError:
        raise error(f"{path}: {what} not found{hint}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read {what} ({exc})") from None
