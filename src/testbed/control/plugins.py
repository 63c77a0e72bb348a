"""Controllers named by a factory: a built-in name, ``module.path:factory`` or ``file.py:factory``.

A factory is any callable that takes no argument and returns a controller: an object with a
``name`` and a ``__call__(obs)`` that maps an `Observation` to (B, N, 2) world-frame velocity
commands (`testbed.control.base.Controller`). A controller that needs its maps before the
first step (to plan, say) also has ``bind(worlds)``, which returns the controller that drives
that batch of episodes (`testbed.episodes.runner.run_episodes` calls it). The built-in
controllers are registered here the same way as a user's, so that every command line resolves
a controller through one path (`testbed.control.files.load_controller`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import re
import sys
from pathlib import Path
from typing import Any

from testbed.errors import ControllerFileError

# the built-in controllers: a name on the command line, and its factory
BUILTIN = {
    "apf": "testbed.control.apf:APFController",
    "gfs-reactive": "testbed.control.files:shipped_reactive",
    "gfs-guided": "testbed.control.files:shipped_guided",
}
_SPEC = re.compile(r"^(?P<module>[A-Za-z_][\w.]*|.+\.py):(?P<factory>[A-Za-z_]\w*)$")


def is_factory(text: str) -> bool:
    """Whether a ``--controller`` argument names a factory (``module.path:NAME``,
    ``file.py:NAME``) rather than a controller file."""
    return _SPEC.match(text) is not None


def absolute(text: str) -> str:
    """A factory argument with its ``file.py`` made absolute (for worker processes that may
    start elsewhere); anything else as it is."""
    m = _SPEC.match(text)
    if m is None or not m["module"].endswith(".py"):
        return text
    return f"{Path(m['module']).resolve()}:{m['factory']}"


def source_file(text: str) -> Path | None:
    """The Python file that defines a factory's module (for a run's provenance), if any."""
    m = _SPEC.match(text)
    if m is None:
        return None
    if m["module"].endswith(".py"):
        path = Path(m["module"])
        return path if path.is_file() else None
    try:
        found = importlib.util.find_spec(m["module"])
    except (ImportError, ValueError):
        return None
    origin = None if found is None else found.origin
    return Path(origin) if origin and Path(origin).is_file() else None


def _module(name: str, text: str) -> Any:  # noqa: ANN401
    """Import a module by dotted name, or load a ``.py`` file as a module."""
    if not name.endswith(".py"):
        try:
            return importlib.import_module(name)
        except ImportError as exc:
            raise ControllerFileError(f"{text}: cannot import {name!r} ({exc})") from None
        except Exception as exc:  # noqa: BLE001 (a user's module: any error is theirs)
            raise ControllerFileError(f"{text}: {name} failed to load "
                                      f"({type(exc).__name__}: {exc})") from None
    path = Path(name).resolve()
    if not path.is_file():
        raise ControllerFileError(f"{text}: no such Python file {name!r}")
    key = "testbed_user_" + hashlib.sha256(str(path).encode()).hexdigest()[:16]
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, path)
    if spec is None or spec.loader is None:
        raise ControllerFileError(f"{text}: cannot load {name!r} as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module  # before it runs, so that its dataclasses can find it
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 (a user's file: any error is theirs, in one line)
        del sys.modules[key]
        raise ControllerFileError(f"{text}: {name} failed to load "
                                  f"({type(exc).__name__}: {exc})") from None
    return module


def from_factory(text: str) -> Any:  # noqa: ANN401
    """The controller that a factory argument's factory returns.

    Raises:
        ControllerFileError: One line naming the problem: a module that does not import, a
            missing factory, a factory that fails, or an object that is not a controller.
    """
    m = _SPEC.match(text)
    if m is None:
        raise ControllerFileError(f"{text!r} is not module.path:NAME or file.py:NAME")
    factory = getattr(_module(m["module"], text), m["factory"], None)
    if not callable(factory):
        raise ControllerFileError(f"{text}: {m['module']} has no callable {m['factory']!r}")
    try:
        controller = factory()
    except Exception as exc:  # noqa: BLE001 (a user's factory: any error is theirs)
        if isinstance(exc, ControllerFileError):
            raise
        raise ControllerFileError(f"{text}: the factory failed "
                                  f"({type(exc).__name__}: {exc})") from None
    check_controller(controller, text)
    return controller


def check_controller(controller: Any, where: str) -> None:  # noqa: ANN401
    """Refuse an object that is not a controller: it needs a non-empty ``name`` and must be
    callable (or have ``bind``).

    Raises:
        ControllerFileError: Naming what is missing.
    """
    name = getattr(controller, "name", None)
    if not isinstance(name, str) or not name:
        raise ControllerFileError(f"{where}: the factory returned {type(controller).__name__},"
                                  " which has no 'name' (a controller needs a name and "
                                  "__call__(obs); see testbed.control.base.Controller)")
    if not callable(controller):
        raise ControllerFileError(f"{where}: the factory returned {type(controller).__name__},"
                                  " which is not callable (a controller maps an Observation "
                                  "to (B, N, 2) commands)")
