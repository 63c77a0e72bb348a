"""The first generation of a training run: the expert genome, uniform, or a warm start."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from testbed.errors import SettingError

INITS = ("expert", "random")  # the first generation: seeded with the expert genome, or uniform
WARM_START = "file"  # run.json's init of a run seeded with a controller file's genome


def first_genome(init: str | None, init_from: Path | str | None
                 ) -> tuple[str, tuple[float, ...] | None, str | None]:
    """A new run's init, and a warm start's genome and file (None, None without one).

    Args:
        init: ``--init`` ("expert", "random" or None for the default, "expert").
        init_from: ``--init-from``: a GFS controller file (or a built-in name) whose genome
            seeds the first generation in the expert's place.

    Raises:
        SettingError: For both ``init`` and ``init_from``, or a file that is not a GFS on the
            training's universes.
        ControllerFileError: For a missing or invalid controller file.
    """
    if init_from is None:
        return init or "expert", None, None
    if init is not None:
        raise SettingError("--init and --init-from both choose the first generation: give one")
    from testbed.control.files import load_controller
    from testbed.control.genome import Universes
    from testbed.control.gfs import GFSController
    from testbed.control.guided import GuidedController

    where = f"--init-from {init_from}"
    controller, _ = load_controller(init_from)
    gfs = controller.gfs if isinstance(controller, GuidedController) else controller
    if not isinstance(gfs, GFSController) or gfs.genomes.shape[0] != 1:
        raise SettingError(f"{where}: not a fuzzy controller with one genome (a GFS file)")
    if gfs.universes != Universes():
        raise SettingError(f"{where}: its universes ({gfs.universes}) are not the training's "
                           f"({Universes()}), so its genome would mean another controller")
    return WARM_START, tuple(float(v) for v in gfs.genomes[0]), str(init_from)


def recorded_start(stored: dict[str, Any]) -> tuple[float, ...] | None:
    """The warm start's genome that run.json's settings record (None for another init).

    Raises:
        ValueError, KeyError, TypeError: For a missing or damaged record.
    """
    if stored.get("init", "expert") != WARM_START:
        return None
    from testbed.control.genome import checked_genome

    return tuple(float(v) for v in checked_genome(stored["init_genome"], "init_genome"))
