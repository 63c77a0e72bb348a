"""Strict reading of TOML values: each names its key and what it should have been."""

from __future__ import annotations

import math
import unicodedata
from pathlib import Path
from typing import Any

import numpy as np

from testbed.errors import ScenarioError

COORDINATE_MAX_M = 1e9  # team positions: far beyond any map (25M cells), and safe to square
NAME_MAX = 100  # characters; a scenario's name also names its output folder


def check_keys(table: dict[str, Any], where: str, required: set[str], optional: set[str]) -> None:
    unknown = sorted(set(table) - required - optional)
    if unknown:
        valid = ", ".join(sorted(required | optional))
        raise ScenarioError(f"{where}: unknown key {unknown[0]!r} (valid keys: {valid})")
    missing = sorted(required - set(table))
    if missing:
        raise ScenarioError(f"{where}: missing required key {missing[0]!r}")


def table(parent: dict[str, Any], key: str, where: str, required: bool = True) -> dict[str, Any]:
    if key not in parent:
        if required:
            raise ScenarioError(f"{where}: missing required section [{key}]")
        return {}
    value = parent[key]
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: [{key}] must be a table, got {type(value).__name__}")
    return value


def folder_name(data: dict[str, Any]) -> str:
    """The scenario's name, which also names its output folder, so it must be a folder name."""
    name = string(data, "name", "scenario")
    if not name.strip():
        raise ScenarioError("scenario: name must not be empty")
    if (len(name) > NAME_MAX or name in (".", "..") or any(c in "/\\|" for c in name)
            or any(unicodedata.category(c).startswith("C") for c in name)):
        # "|" would also break the report's tables
        raise ScenarioError(f"scenario: name {name[:40]!r} must be usable as a folder name: at "
                            f"most {NAME_MAX} characters, not '.' or '..', and no '/', '\\', "
                            "'|' or control characters")
    return name


def pixel_window(table: dict[str, Any], key: str, where: str
                 ) -> tuple[int, int, int, int] | None:
    """A DEM's pixel window [col_off, row_off, width, height], or None if not given."""
    if key not in table:
        return None
    w = table[key]
    if (not isinstance(w, list) or len(w) != 4
            or any(isinstance(v, bool) or not isinstance(v, int) for v in w)):
        raise ScenarioError(f"{where}.{key} must be integers [col_off, row_off, width, height]")
    if w[0] < 0 or w[1] < 0 or w[2] <= 0 or w[3] <= 0:
        raise ScenarioError(f"{where}.{key} needs offsets >= 0 and a positive width and height")
    return (w[0], w[1], w[2], w[3])


def number(table: dict[str, Any], key: str, where: str, default: float | None = None,
            positive: bool = False, nonnegative: bool = False) -> float:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing required key {key!r}")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f"{where}.{key} must be a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{where}.{key} must be finite, got {value}")
    if positive and value <= 0:
        raise ScenarioError(f"{where}.{key} must be positive, got {value:g}")
    if nonnegative and value < 0:
        raise ScenarioError(f"{where}.{key} must not be negative, got {value:g}")
    return value


def integer(table: dict[str, Any], key: str, where: str, default: int | None = None,
             minimum: int | None = None) -> int:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing required key {key!r}")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{where}.{key} must be an integer, got {type(value).__name__}")
    if minimum is not None and value < minimum:
        raise ScenarioError(f"{where}.{key} must be at least {minimum}, got {value}")
    return value


def string(table: dict[str, Any], key: str, where: str, default: str | None = None,
            choices: tuple[str, ...] | None = None) -> str:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing required key {key!r}")
        return default
    value = table[key]
    if not isinstance(value, str):
        raise ScenarioError(f"{where}.{key} must be a string, got {type(value).__name__}")
    if choices is not None and value not in choices:
        raise ScenarioError(f"{where}.{key} = {value!r} is not one of: {', '.join(choices)}")
    return value


def file_path(table: dict[str, Any], key: str, where: str, base_dir: Path) -> Path:
    """A file path, relative to the scenario's directory, made absolute."""
    text = string(table, key, where)
    if not text or "\0" in text:
        raise ScenarioError(f"{where}.{key} must be a file path, got {text!r}")
    try:
        return (base_dir / text).resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop raises RuntimeError
        raise ScenarioError(f"{where}.{key}: cannot resolve {text!r} ({exc})") from None


def vector(table: dict[str, Any], key: str, where: str, length: int,
            default: tuple[float, ...] | None = None, positive: bool = False) -> tuple[float, ...]:
    if key not in table:
        if default is None:
            raise ScenarioError(f"{where}: missing required key {key!r}")
        return default
    value = table[key]
    if isinstance(value, int | float) and not isinstance(value, bool) and length == 2:
        value = [value, value]  # a scalar size means a square
    if (not isinstance(value, list) or len(value) != length
            or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)):
        raise ScenarioError(f"{where}.{key} must be a list of {length} numbers")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise ScenarioError(f"{where}.{key} must be finite")
    if positive and any(v <= 0 for v in out):
        raise ScenarioError(f"{where}.{key} must be positive, got {list(out)}")
    return out


def points(table: dict[str, Any], key: str, where: str) -> np.ndarray:
    if key not in table:
        raise ScenarioError(f"{where}: missing required key {key!r}")
    value = table[key]
    ok = isinstance(value, list) and len(value) > 0 and all(
        isinstance(row, list) and len(row) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in row)
        for row in value
    )
    if not ok:
        raise ScenarioError(f"{where}.{key} must be a non-empty list of [x, y] pairs of numbers")
    try:
        arr = np.asarray(value, dtype=float)
    except OverflowError:  # an integer too large for a float
        arr = np.array([np.inf])
    if not np.all(np.isfinite(arr)) or np.abs(arr).max() > COORDINATE_MAX_M:
        raise ScenarioError(f"{where}.{key} must be finite and within +-{COORDINATE_MAX_M:g} m")
    return arr


def convex_polygon(verts: np.ndarray, where: str) -> np.ndarray:
    """A polygon checked (at least 3 distinct vertices of a convex polygon with an area, once
    round) and ordered counter-clockwise: a prism's footprint.

    Raises:
        ScenarioError: If it is not such a polygon.
    """
    if len(verts) < 3:
        raise ScenarioError(f"{where}: a prism's footprint needs at least 3 vertices, got "
                            f"{len(verts)}")
    edges = np.roll(verts, -1, axis=0) - verts
    if np.any(np.hypot(edges[:, 0], edges[:, 1]) < 1e-6):
        raise ScenarioError(f"{where}: two consecutive vertices coincide")
    if np.sum(verts[:, 0] * np.roll(verts[:, 1], -1) - np.roll(verts[:, 0], -1) * verts[:, 1]) < 0:
        verts = verts[::-1].copy()  # clockwise (a negative signed area): turned round
        edges = np.roll(verts, -1, axis=0) - verts
    turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    scale = float(np.max(np.abs(verts))) ** 2
    heading = np.arctan2(edges[:, 1], edges[:, 0])
    winding = np.sum((np.roll(heading, -1) - heading) % (2 * np.pi)) / (2 * np.pi)
    if not np.all(turns > 1e-9 * scale) or abs(winding - 1.0) > 1e-6:  # once round, convex
        raise ScenarioError(f"{where}: the vertices must go round a convex polygon in order "
                            "(a straight or reflex corner, or crossing edges, was found)")
    return verts
