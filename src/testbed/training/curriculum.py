"""The curriculum of a guided training run: from open maps to cluttered ones."""

from __future__ import annotations

from pathlib import Path

FIRST_STAGE_SHARE = 0.4  # the first (open) stage's share of the generations


def curriculum(scenarios: list[Path], generations: int) -> tuple[tuple[tuple[int, ...], int],
                                                                   ...]:
    """Open to cluttered: the more open half of the scenarios (by obstacle share) for 40% of
    the generations, then all of them; one stage for fewer than 4 scenarios."""
    if len(scenarios) < 4:
        return ((tuple(range(len(scenarios))), generations),)
    from testbed.sim.world import load_world

    share = [float(load_world(p).tmap.obstacles.mean()) for p in scenarios]
    order = sorted(range(len(scenarios)), key=lambda i: (share[i], i))
    first = round(FIRST_STAGE_SHARE * generations)
    return ((tuple(sorted(order[:len(order) // 2])), first),
            (tuple(range(len(scenarios))), generations - first))
