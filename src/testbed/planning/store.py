"""An opt-in on-disk store of plans, so that runs on the same maps and tasks plan once.

Set ``TESTBED_PLAN_CACHE`` to a folder (or pass ``benchmark --plan-cache DIR``) and every
plan a process computes is kept there under a SHA-256 of everything it depends on: the
traversability mask and cell size, the elevation the tilt is measured on, the team's attach
points, the start and goal poses, the clearance and the planner's settings (the tilt's among
them), the source of the planning code and the NumPy and SciPy
versions. A plan read back is the plan computed (its arrays are stored exactly), so a result
does not depend on whether the store was used; a change to any input, or to the code, is a
new key. Entries are written atomically; one that cannot be read is planned again. Worker
processes inherit the variable; Ray workers on other machines plan for themselves.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from dataclasses import MISSING, fields
from pathlib import Path

import numpy as np
import scipy

from testbed.planning.lattice import Plan

ENV = "TESTBED_PLAN_CACHE"
_SOURCES = ("lattice.py", "plan.py", "raster.py", "moves.py", "tilt.py", "guide.py", "store.py",
            "../terrain/clearance.py", "../terrain/elevation.py")


@functools.lru_cache(maxsize=1)
def _code() -> bytes:
    """The planning code's source and the numerical libraries' versions."""
    h = hashlib.sha256()
    here = Path(__file__).parent
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    h.update(f"numpy {np.__version__} scipy {scipy.__version__}".encode())
    return h.digest()


def plan_key(traversable: np.ndarray, cell: tuple[float, float], offsets: np.ndarray,
             poses: np.ndarray, settings: tuple[float, ...],
             elevation: np.ndarray | None = None) -> str:
    """The key of a plan: a hex SHA-256 of its inputs and of the planning code (with the
    elevation, in [m], where the planner measures the tilt on it)."""
    h = hashlib.sha256(_code())
    mask = np.ascontiguousarray(traversable, dtype=bool)
    parts = [np.array(mask.shape, dtype=np.int64), np.packbits(mask),
             np.array(cell, dtype=np.float64), np.asarray(offsets, dtype=np.float64),
             np.asarray(poses, dtype=np.float64), np.array(settings, dtype=np.float64)]
    if elevation is not None:
        z = np.asarray(elevation, dtype=np.float64)
        parts += [np.array(z.shape, dtype=np.int64), z]
    for part in parts:
        h.update(np.ascontiguousarray(part).tobytes())
        h.update(b"|")
    return h.hexdigest()


def folder() -> Path | None:
    """The store's folder, if ``TESTBED_PLAN_CACHE`` names one."""
    value = os.environ.get(ENV, "").strip()
    return Path(value) if value else None


def load(where: Path, key: str) -> tuple[bool, Plan | None]:
    """(found, plan): a stored plan (None: stored as "no plan"), or (False, None). A field
    that the entry lacks and `Plan` has a default for takes the default."""
    path = where / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as data:
            if bool(data["none"]):
                return True, None
            return True, Plan(**{f.name: (data[f.name] if data[f.name].ndim else
                                          float(data[f.name])) for f in fields(Plan)
                                 if f.name in data or f.default is MISSING})
    except (OSError, KeyError, ValueError, EOFError):
        return False, None


def save(where: Path, key: str, plan: Plan | None) -> None:
    """Store a plan (or that there is none) under its key, atomically."""
    where.mkdir(parents=True, exist_ok=True)
    arrays = {"none": np.array(plan is None)}
    if plan is not None:
        arrays.update({f.name: np.asarray(getattr(plan, f.name)) for f in fields(Plan)})
    fd, tmp = tempfile.mkstemp(dir=where, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as out:
            np.savez(out, **arrays)
        os.replace(tmp, where / f"{key}.npz")
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
