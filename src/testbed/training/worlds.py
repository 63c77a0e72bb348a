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


def admitted_seeds(first: int, count: int, size_m: float, world: dict[str, float] | None,
                   tries: int = 4) -> tuple[int, ...]:
    """The seeds of a guided run's generated maps, from ``first`` on.

    On the known world they are the next ``count`` seeds: every generated map has a way by
    construction. On the orbital world a map is admitted only where the benchmark's yardstick
    (`testbed.results.yardstick`: the lattice on its truth, every rock known) has a plan, the
    benchmark's "maps with a plan": a map whose rocks close every way teaches a genome
    nothing, since no genome can deliver the box there. The rule reads the map alone, so it
    is fixed before any controller runs on a map.

    Raises:
        SettingError: Where fewer than ``count`` of the first ``tries * count`` seeds have a
            plan.
    """
    if world is None:
        return tuple(range(first, first + count))
    from testbed.results.yardstick import yardstick
    from testbed.scenario.generate import generate, map_spec, orbital_world

    kept: list[int] = []
    for seed in range(first, first + tries * count):
        if len(kept) == count:
            break
        made = orbital_world(generate(seed, map_spec(seed, size_m)), world["rock_abundance"],
                             world["sensing_range_m"])
        if yardstick(made)[0] is not None:
            kept.append(seed)
    if len(kept) < count:
        raise SettingError(f"only {len(kept)} of {tries * count} orbital maps from seed {first} "
                           f"have a way for the team at rock abundance "
                           f"{world['rock_abundance']:g}: ask for fewer --maps or less "
                           "--rock-abundance")
    return tuple(kept)
