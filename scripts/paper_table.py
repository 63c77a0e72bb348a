"""Print the shipped controller's row of the paper table for each of the five scenarios (JSON).

``python scripts/paper_table.py [CONTROLLER]`` (default: the shipped default controller): one
MuJoCo episode per scenario (about 20 s), as
``python -m testbed.report`` runs it, without the figures, the APF and the path estimates.
`scripts/upgrade.py` runs it under the locked and the candidate versions and prints the
differences.
"""

from __future__ import annotations

import json
import sys

from testbed._repo import paper_scenarios
from testbed.control.files import load_controller
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.results.report import meets_paper
from testbed.sim.world import load_world


def table(source: str | None = None) -> dict[str, dict]:
    """Scenario name -> end, path ratio, tilt, final error, closest approach and the paper
    verdict, for a controller file (None: the default controller)."""
    controller, _ = load_controller(source)
    rows = {}
    for path in paper_scenarios():
        world = load_world(path)
        m = episode_metrics(run_episode(world, controller, "mujoco", exact_energy=True), world)
        rows[world.scenario.name] = {
            "end": m.end_label,
            "path_ratio": round(m.path_ratio, 4),
            "max_abs_roll_deg": round(m.max_abs_roll_deg, 3),
            "max_abs_pitch_deg": round(m.max_abs_pitch_deg, 3),
            "max_final_error_m": round(max(m.final_error_m), 3),
            "min_obstacle_distance_m": round(m.min_obstacle_distance_m, 3),
            "meets_paper": meets_paper(m, world.scenario.limits.max_tilt_deg),
        }
    return rows


if __name__ == "__main__":
    print(json.dumps(table(sys.argv[1] if len(sys.argv) > 1 else None), indent=1))
