"""Files: atomic writes (bytes, text, JSON, pickle), restricted pickle loading, output folders."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import pickle
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from testbed.errors import CheckpointError, OutputError, RunError

__all__ = [
    "NUMPY_PICKLE_GLOBALS",
    "atomic_pickle",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "json_safe",
    "load_pickle",
    "prepare_out_dir",
    "prepare_out_file",
    "run_lock",
]

_DEFAULT_MODE = 0o644


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _fsync_directory(directory: Path) -> None:
    """Flush a directory entry to disk (best effort; a no-op where unsupported)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see either the old or the new file, never a mix.

    The bytes go to a temporary file in the same directory (``.<name>.<random>.tmp``), which is
    flushed and fsynced and then moved over ``path`` with :func:`os.replace`; the directory is
    fsynced afterwards (best effort). On any error the temporary file is removed and ``path`` is
    left untouched. The new file keeps the mode of the file it replaces, or gets ``0o644``.

    Args:
        path: Destination file; its parent directory must exist.
        data: The complete new contents.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    try:
        mode = os.stat(target).st_mode & 0o7777
    except FileNotFoundError:
        mode = _DEFAULT_MODE
    fd, tmp_name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, mode)
        os.replace(tmp_name, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp_name)
        raise
    _fsync_directory(directory)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Atomically write ``text`` to ``path`` (see :func:`atomic_write_bytes`).

    Args:
        path: Destination file.
        text: The complete new contents.
        encoding: Text encoding.
    """
    atomic_write_bytes(path, text.encode(encoding))


def atomic_write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Atomically write ``obj`` as JSON (``indent=2``, ``sort_keys=True``, trailing newline).

    Args:
        path: Destination file.
        obj: A JSON-serialisable object.

    Raises:
        TypeError: ``obj`` is not JSON-serialisable (nothing is written).
    """
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def atomic_pickle(path: str | os.PathLike[str], obj: Any) -> None:
    """Atomically write ``obj`` pickled with the highest protocol (see :func:`atomic_write_bytes`).

    The object is pickled completely in memory first, so an unpicklable object leaves the
    existing file untouched.

    Args:
        path: Destination file.
        obj: A picklable object.
    """
    atomic_write_bytes(path, pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


# numpy's globals in a pickle of arrays, dtypes and scalars (numpy 1.x and 2.x module names)
NUMPY_PICKLE_GLOBALS = frozenset({
    ("numpy", "dtype"), ("numpy", "ndarray"),
    *((f"numpy.{core}.{module}", name) for core in ("core", "_core") for module, name in (
        ("numeric", "_frombuffer"), ("multiarray", "_reconstruct"), ("multiarray", "scalar"))),
})


class _RestrictedUnpickler(pickle.Unpickler):
    """An unpickler that resolves only the globals it is given (no arbitrary code), and the
    old names of moved classes to their new places."""

    def __init__(self, file: io.BytesIO, allowed: frozenset[tuple[str, str]],
                 renamed: Mapping[tuple[str, str], tuple[str, str]]) -> None:
        super().__init__(file)
        self.allowed = allowed
        self.renamed = renamed

    def find_class(self, module: str, name: str) -> Any:  # noqa: D102
        module, name = self.renamed.get((module, name), (module, name))
        if (module, name) not in self.allowed:
            raise pickle.UnpicklingError(f"{module}.{name} is not allowed in this file")
        return super().find_class(module, name)


def load_pickle(path: str | os.PathLike[str],
                allowed: frozenset[tuple[str, str]] | None = None,
                renamed: Mapping[tuple[str, str], tuple[str, str]] | None = None) -> Any:
    """Load a pickle written by :func:`atomic_pickle`.

    Unpickling can execute code. With ``allowed``, only those (module, name) globals are
    resolved, so a crafted file cannot run any; without it, only load files you (or your own
    runs) wrote.

    Args:
        path: The pickle file.
        allowed: The globals the file may name (e.g. ``NUMPY_PICKLE_GLOBALS`` and the
            caller's own classes); ``None`` allows any.
        renamed: Old (module, name) of a global -> where it lives now (files written before
            a class moved still load); only with ``allowed``.

    Returns:
        The unpickled object.

    Raises:
        CheckpointError: The file is missing, unreadable, not a valid pickle, or names a
            global outside ``allowed``.
    """
    target = Path(path)
    try:
        data = target.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"checkpoint not found: {target}") from None
    except OSError as exc:
        raise CheckpointError(f"cannot read checkpoint {target}: {_one_line(exc)}") from None
    try:
        if allowed is None:
            return pickle.loads(data)
        return _RestrictedUnpickler(io.BytesIO(data), allowed, renamed or {}).load()
    except Exception as exc:  # any unpickling failure means a corrupt or foreign file
        raise CheckpointError(f"corrupt checkpoint {target}: {_one_line(exc)}") from None


def json_safe(obj: Any) -> Any:
    """A JSON-ready copy of nested dicts and lists whose non-finite floats become None."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    return obj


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


@contextlib.contextmanager
def run_lock(run_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on a run directory (one training run at a time in it)."""
    import fcntl

    fd = os.open(run_dir / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise RunError(f"{run_dir}: another training run is using this directory"
                           ) from None
        yield
    finally:
        os.close(fd)  # releases the lock
