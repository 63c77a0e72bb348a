"""Record the shipped controller's final positions on the paper's scenarios (MuJoCo).

Run after shipping a new controller: ``python scripts/update_goldens.py``. It writes
tests/golden/final_positions.json, which tests/test_regression.py checks against.
"""

from __future__ import annotations

import json
from pathlib import Path

from testbed.controllers import default_controller_path, load_controller
from testbed.evaluate import default_scenarios
from testbed.regression import file_sha256, final_state

OUT = Path(__file__).resolve().parents[1] / "tests" / "golden" / "final_positions.json"


def main() -> None:
    """Write the golden file."""
    path = default_controller_path()
    if path is None:
        raise SystemExit("no trained controller in models/")
    controller, _ = load_controller(str(path))
    doc = {"controller_sha256": file_sha256(path),
           "scenarios": {p.stem: final_state(p, controller) for p in default_scenarios()}}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(doc, indent=2) + "\n")
    for name, s in doc["scenarios"].items():
        print(name, s["reason"], s["time_s"], [round(e, 3) for e in s["final_error_m"]])
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
