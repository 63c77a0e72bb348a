"""The curriculum of a guided training run: from open maps to cluttered ones."""

from __future__ import annotations

FIRST_STAGE_SHARE = 0.4  # the first (open) stage's share of the generations


def curriculum(share: list[float], generations: int) -> tuple[tuple[tuple[int, ...], int],
                                                              ...]:
    """Open to cluttered, from each scenario's obstacle share: the more open half of the
    scenarios for 40% of the generations, then all of them; one stage for fewer than 4."""
    if len(share) < 4:
        return ((tuple(range(len(share))), generations),)
    order = sorted(range(len(share)), key=lambda i: (share[i], i))
    first = round(FIRST_STAGE_SHARE * generations)
    return ((tuple(sorted(order[:len(order) // 2])), first),
            (tuple(range(len(share))), generations - first))
