"""Print the shipped controller's row of the paper table for each of the five scenarios (JSON).

``python scripts/paper_table.py``: one MuJoCo episode per scenario (about 20 s), as
``python -m testbed.report`` runs it, without the figures, the APF and the path estimates.
`scripts/upgrade.py` runs it under the locked and the candidate versions and prints the
differences.
"""

from __future__ import annotations

import json

from testbed.controllers import load_controller
from testbed.episode import run_episode
from testbed.evaluate import default_scenarios
from testbed.metrics import episode_metrics
from testbed.report import meets_paper
from testbed.scenario import load_scenario
from testbed.world import build_world


def table() -> dict[str, dict]:
    """Scenario name -> end, path ratio, tilt, final error and the paper verdict."""
    controller, _ = load_controller(None)
    rows = {}
    for path in default_scenarios():
        world = build_world(load_scenario(path))
        m = episode_metrics(run_episode(world, controller, "mujoco", exact_energy=True), world)
        rows[world.scenario.name] = {
            "end": m["reason"] + (f", {m['timeout_kind']}" if m["timeout_kind"] else ""),
            "path_ratio": round(m["path_ratio"], 4),
            "max_abs_roll_deg": round(m["max_abs_roll_deg"], 3),
            "max_abs_pitch_deg": round(m["max_abs_pitch_deg"], 3),
            "max_final_error_m": round(max(m["final_error_m"]), 3),
            "meets_paper": meets_paper(m, world.scenario.traversability.max_slope_deg),
        }
    return rows


if __name__ == "__main__":
    print(json.dumps(table(), indent=1))
