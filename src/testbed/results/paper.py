"""The results Choi & Kim (AAS 21-238) report for their five scenarios, Section 4."""

from __future__ import annotations

# total path length [m] and straight-line sum [m] per scenario
PAPER = {
    "train-1": (419.03, 396.02),
    "train-2": (369.23, 356.10),
    "test-1": (351.84, 286.37),
    "test-2": (419.09, 405.01),
    "test-3": (328.59, 322.50),
}


def paper_ratio(name: str) -> float:
    """The paper's total path length over the straight-line sum for a scenario."""
    path, straight = PAPER[name]
    return path / straight
