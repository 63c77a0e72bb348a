"""The world of a guided run's generated maps: the known world, or the orbital world's."""

from __future__ import annotations

import math

from testbed.errors import SettingError

WORLDS = ("known", "orbital")


def orbital_maps(world: str, rock_abundance: float | None, sensing_range_m: float | None
                 ) -> dict[str, float] | None:
    """The orbital world of a guided run's maps, its rock abundance and sensing range (the
    benchmark's defaults where None), or None for the known world.

    Raises:
        SettingError: For an unknown world, or rock or sensing settings without the orbital
            world or out of range.
    """
    from testbed.scenario.generate import ORBITAL_ABUNDANCE, ORBITAL_RANGE_M
    from testbed.scenario.spec import LimitsSpec

    if world not in WORLDS:
        raise SettingError(f"--world {world!r}: expected one of {', '.join(WORLDS)}")
    if world == "known":
        if (rock_abundance, sensing_range_m) != (None, None):
            raise SettingError("--rock-abundance and --sensing-range need --world orbital")
        return None
    k = ORBITAL_ABUNDANCE if rock_abundance is None else float(rock_abundance)
    reach = ORBITAL_RANGE_M if sensing_range_m is None else float(sensing_range_m)
    threshold = LimitsSpec().collision_threshold_m
    if not 0.0 <= k <= 1.0:
        raise SettingError(f"--rock-abundance {k:g}: must be a fraction in [0, 1]")
    if not (math.isfinite(reach) and reach > threshold):
        raise SettingError(f"--sensing-range {reach:g}: must exceed the generated maps' "
                           f"collision threshold ({threshold:g} m)")
    return {"rock_abundance": k, "sensing_range_m": reach}
