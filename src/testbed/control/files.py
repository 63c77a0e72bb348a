"""Controller files: the GFS's JSON document, and ``--controller`` (a name or a file) resolved."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from testbed._repo import models_dir
from testbed.control import plugins
from testbed.control.apf import APF_PARAMETERS, APFController
from testbed.control.base import Controller
from testbed.control.genome import N_GENES, Universes, fis_pair
from testbed.control.gfs import GFSController
from testbed.control.guided import GuidedController
from testbed.control.knowledge import Link
from testbed.control.plugins import BUILTIN, from_factory, is_factory
from testbed.control.replanning import Replanning
from testbed.errors import ControllerFileError, finite_number, read_text_file
from testbed.planning.guide import Guidance

REACTIVE_FILE = "controller.json"  # the reactive GFS shipped in models/ (the paper's method)
GUIDED_FILE = "controller_guided.json"  # the planner-guided GFS shipped in models/


def reactive_controller_path() -> Path | None:
    """The reactive GFS shipped in models/, if there is one."""
    path = models_dir() / REACTIVE_FILE
    return path if path.exists() else None


def default_controller_path() -> Path | None:
    """The best controller shipped in models/: the planner-guided GFS, else the reactive
    one (None if neither is shipped)."""
    path = models_dir() / GUIDED_FILE
    return path if path.exists() else reactive_controller_path()


def shipped_reactive() -> Controller:
    """The reactive GFS shipped in models/ (the built-in ``gfs-reactive``).

    Raises:
        ControllerFileError: If models/ ships none.
    """
    path = reactive_controller_path()
    if path is None:
        raise ControllerFileError(f"gfs-reactive: models/{REACTIVE_FILE} is not shipped")
    return load_controller(path)[0]


def shipped_guided() -> Controller:
    """The planner-guided GFS shipped in models/ (the built-in ``gfs-guided``).

    Raises:
        ControllerFileError: If models/ ships none.
    """
    path = models_dir() / GUIDED_FILE
    if not path.exists():
        raise ControllerFileError(f"gfs-guided: models/{GUIDED_FILE} is not shipped")
    return load_controller(path)[0]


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
        return gfs_from_dict(data, where)
    raise ControllerFileError(f"{where}: unknown controller type {kind!r} (valid: apf, gfs)")


def load_controller(arg: str | Path | None) -> tuple[Controller, str]:
    """Resolve a ``--controller`` argument.

    Args:
        arg: A built-in name (`testbed.control.plugins.BUILTIN`: apf, gfs-reactive,
            gfs-guided), a factory (``module.path:NAME`` or ``file.py:NAME``, called with no
            argument), a path to a controller JSON file, or None for the best trained
            controller shipped in models/ (`default_controller_path`; the APF baseline if
            none is shipped).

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
        return from_factory(BUILTIN[str(arg)]), f"{arg} (built-in)"
    if isinstance(arg, str) and is_factory(arg):
        return from_factory(arg), arg
    path = Path(arg)
    text = read_text_file(path, ControllerFileError, "controller file",
                          f" (or a built-in: {', '.join(BUILTIN)}; or a factory, "
                          "module.path:NAME or file.py:NAME)")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ControllerFileError(f"{path}: not valid JSON ({exc})") from None
    except RecursionError:
        raise ControllerFileError(f"{path}: not a controller file (JSON nested too deeply)"
                                  ) from None
    return controller_from_dict(data, str(path)), str(path)


def source_file(arg: str) -> Path | None:
    """The file a ``--controller`` argument's controller comes from, for a run's provenance:
    the controller file (a shipped GFS's for its built-in name), or the Python file that
    defines a factory; None for one without a file of its own (the APF)."""
    shipped = {"gfs-reactive": reactive_controller_path(),
               "gfs-guided": models_dir() / GUIDED_FILE}
    if arg in shipped:
        path = shipped[arg]
    elif arg in BUILTIN:
        return None
    else:
        path = plugins.source_file(arg) if is_factory(arg) else Path(arg)
    return path if path is not None and path.is_file() else None


def with_baseline(controller: Controller) -> list[tuple[str, Controller]]:
    """The runs of a comparison: ("trained", the controller) and ("apf", the APF baseline), or
    the baseline alone when it is the controller asked for (so that it is not shown twice)."""
    baseline = APFController()
    return [("apf", baseline)] if controller == baseline else [("trained", controller),
                                                               ("apf", baseline)]


def controller_dict(genome: np.ndarray, universes: Universes, extra: dict[str, Any],
                    guidance: Guidance | None = None,
                    replanning: Replanning | None = None) -> dict[str, Any]:
    """A controller file's JSON document for one genome (with the decoded FISs); with
    ``guidance``, a planner-guided GFS, and with ``replanning`` too one that re-plans."""
    from testbed.control.fis.dicts import fis_to_dict

    f1, f2 = fis_pair(genome, universes)
    return {
        "type": "gfs",
        "format_version": 1,
        "genome": [float(v) for v in np.asarray(genome, dtype=float)],
        "universes": {k: float(v) for k, v in universes.__dict__.items()},
        **({} if guidance is None else {"guidance": guidance.to_dict()}),
        **({} if replanning is None else {"replanning": replanning_record(replanning)}),
        "fis": {"target": fis_to_dict(f1), "obstacle": fis_to_dict(f2)},
        **extra,
    }


UNIVERSE_MAX_M = 1e5  # largest distance universe in a controller file [m]
UNIVERSE_MAX_MPS = 1e3  # largest speed universe [m/s]


def gfs_from_dict(data: dict[str, Any], where: str) -> GFSController | GuidedController:
    """Rebuild a GFS controller from its file; the genome is authoritative. A file with a
    ``guidance`` object is a planner-guided GFS, and one with a ``replanning`` object too a
    guided GFS that re-plans as it learns the ground (`testbed.control.replanning`).

    Raises:
        ControllerFileError: For a missing or malformed genome, universes or guidance.
    """
    guidance, replanning = None, None
    if "guidance" in data:
        try:
            guidance = Guidance.from_dict(data["guidance"])
        except (ValueError, TypeError) as exc:
            raise ControllerFileError(f"{where}: {exc}") from None
    if "replanning" in data:
        if guidance is None:
            raise ControllerFileError(f"{where}: 'replanning' needs a 'guidance' (a guided GFS)")
        try:
            replanning = replanning_of(data["replanning"])
        except (ValueError, TypeError) as exc:
            raise ControllerFileError(f"{where}: {exc}") from None
    genome = data.get("genome")
    genes = [finite_number(v) for v in genome] if isinstance(genome, list) else []
    if len(genes) != N_GENES or any(v is None or not 0.0 <= v <= 1.0 for v in genes):
        raise ControllerFileError(f"{where}: 'genome' must be a list of {N_GENES} numbers in "
                                  "[0, 1]")
    g = np.array(genes, dtype=float)
    raw = data.get("universes", {})
    valid = set(Universes.__dataclass_fields__)
    if not isinstance(raw, dict) or set(raw) - valid:
        bad = sorted(set(raw) - valid) if isinstance(raw, dict) else ["(not an object)"]
        raise ControllerFileError(f"{where}: unknown universe {bad[0]!r} "
                                  f"(valid: {', '.join(sorted(valid))})")
    values = {k: finite_number(v) for k, v in raw.items()}
    for k, v in values.items():
        top = UNIVERSE_MAX_MPS if k.endswith("_mps") else UNIVERSE_MAX_M
        if v is None or not 0 < v <= top:
            raise ControllerFileError(f"{where}: universe {k!r} must be a number in (0, {top:g}],"
                                      f" got {raw[k]!r}")
    universes = Universes(**values)
    gfs = GFSController(g, universes)
    return gfs if guidance is None else GuidedController(gfs, guidance, replanning=replanning)


def replanning_record(replanning: Replanning | None) -> dict | None:
    """A `Replanning` as a controller file's (and a training's run.json's) ``replanning``
    object, which `replanning_of` reads back: its numbers; the link is left out, so the
    reader gives it the default one."""
    if replanning is None:
        return None
    return {name: getattr(replanning, name) for name in Replanning.__dataclass_fields__
            if name != "link"}


def replanning_of(data: object) -> Replanning:
    """A `Replanning` from a controller file's ``replanning`` object (its ``link`` too).

    Raises:
        ValueError: For an unknown key or a bad value.
    """
    if not isinstance(data, dict):
        raise ValueError("'replanning' must be an object")
    valid = set(Replanning.__dataclass_fields__)
    unknown = sorted(set(data) - valid)
    if unknown:
        raise ValueError(f"unknown replanning setting {unknown[0]!r} (valid: "
                         f"{', '.join(sorted(valid))})")
    values = dict(data)
    if "link" in values:
        link = values["link"]
        if not isinstance(link, dict) or set(link) - set(Link.__dataclass_fields__):
            raise ValueError(f"'replanning.link' must be an object with keys of "
                             f"{', '.join(Link.__dataclass_fields__)}")
        values["link"] = Link(**link)
    defaults = {n: f.default for n, f in Replanning.__dataclass_fields__.items()}
    for name, value in values.items():
        if defaults[name] is None and value is None:  # an optional setting, off
            continue
        if isinstance(defaults[name], bool):
            if not isinstance(value, bool):
                raise ValueError(f"replanning {name!r} must be true or false, got {value!r}")
            continue
        if name != "link" and (not isinstance(value, int | float) or isinstance(value, bool)
                               or not math.isfinite(value) or value < 0):
            raise ValueError(f"replanning {name!r} must be a finite number >= 0, got {value!r}")
    return Replanning(**values)
