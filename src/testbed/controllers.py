"""Controller files: resolve ``--controller`` (a name or a JSON file) to a controller."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from testbed.controller import APF_PARAMETERS, APFController, Controller
from testbed.errors import ControllerFileError, read_text_file

BUILTIN = ("apf",)
DEFAULT_CONTROLLER_FILE = "controller.json"  # the trained controller shipped in models/


def default_controller_path() -> Path | None:
    """The trained controller shipped in models/, if there is one."""
    from testbed.world import models_dir

    path = models_dir() / DEFAULT_CONTROLLER_FILE
    return path if path.exists() else None


def controller_from_dict(data: Any, where: str) -> Controller:
    """Build a controller from a controller file's JSON document.

    Raises:
        ControllerFileError: Naming the problem.
    """
    if not isinstance(data, dict):
        raise ControllerFileError(f"{where}: a controller file must hold a JSON object")
    kind = data.get("type")
    if kind == "apf":
        params = data.get("params", {})
        if not isinstance(params, dict):
            raise ControllerFileError(f"{where}: 'params' must be an object")
        unknown = sorted(set(params) - set(APF_PARAMETERS))
        if unknown:
            raise ControllerFileError(f"{where}: unknown APF parameter {unknown[0]!r} "
                                      f"(valid: {', '.join(sorted(APF_PARAMETERS))})")
        try:
            return APFController(**params)
        except ValueError as exc:
            raise ControllerFileError(f"{where}: {exc}") from None
    if kind == "gfs":
        from testbed.gfs import gfs_from_dict

        return gfs_from_dict(data, where)
    raise ControllerFileError(f"{where}: unknown controller type {kind!r} (valid: apf, gfs)")


def load_controller(arg: str | Path | None) -> tuple[Controller, str]:
    """Resolve a ``--controller`` argument.

    Args:
        arg: "apf", a path to a controller JSON file, or None for the trained controller
            shipped in models/ (the APF baseline if none is shipped).

    Returns:
        (controller, a description of where it came from).

    Raises:
        ControllerFileError: For a missing, unreadable or invalid file.
    """
    if arg is None:
        path = default_controller_path()
        if path is None:
            return APFController(), "apf (built-in; no trained controller in models/)"
        arg = path
    if str(arg) in BUILTIN:
        return APFController(), "apf (built-in)"
    path = Path(arg)
    text = read_text_file(path, ControllerFileError, "controller file",
                          f" (or use one of: {', '.join(BUILTIN)})")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ControllerFileError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise ControllerFileError(f"{path}: not a controller file (JSON nested too deeply)"
                                  ) from None
    return controller_from_dict(data, str(path)), str(path)


def with_baseline(controller: Controller) -> list[tuple[str, Controller]]:
    """The runs of a comparison: ("trained", the controller) and ("apf", the APF baseline), or
    the baseline alone when it is the controller asked for (so that it is not shown twice)."""
    baseline = APFController()
    return [("apf", baseline)] if controller == baseline else [("trained", controller),
                                                               ("apf", baseline)]
