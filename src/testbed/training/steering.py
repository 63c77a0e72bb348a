"""A guided run's guidance: what its training episodes steer with, and what its file steers with.

The two can differ in the steering rules only. A guided run trains with ``--guidance`` (by
default `Guidance()`: FIS2 heeds every obstacle, each robot's look-ahead along its own
path), and the controller file it writes steers as trained, with the run-time rules of
`RUN_RULES` switched on where the training left them off, then with any ``--run-guidance``
changes: FIS2 heeding only obstacles nearer than the robot's path keeps
(``heed_below_plan_m``), the look-ahead along the plan, and rigid steering with shared
pushes (`testbed.control.rigid`: the GFS that drove each robot to its own look-ahead point
drives the object to its look-ahead pose, and every robot its vertex of that motion).
Trained without the first two rules and run with them, each of four genomes (three training
seeds and the shipped one) reached more of 340 maps than run as trained (334-335 against
327-333), and the one seed trained with them collided on a benchmark map that the shipped
genome run with them reaches (BENCHMARKS.md, "Training seeds, trained without the two rules
and run with them"). The plan's settings (margin, lattice) stay the training's: its episodes
drove those plans. Rigid steering changes how the robots' commands combine, not what FIS1
and FIS2 map: the shipped genome, trained steering each robot to its own point, delivers as
often with it at a ninth of the energy (BENCHMARKS.md).
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any

from testbed.control.files import replanning_of
from testbed.control.replanning import Replanning
from testbed.errors import SettingError
from testbed.planning.guide import Guidance
from testbed.training.fitness import name_values

# how a guided run's episodes on the orbital world re-plan unless --replanning says otherwise:
# as the shipped re-planning controller does (models/controller_guided_replanning.json)
ORBITAL_REPLANNING: dict[str, float] = {"clearance_extra_m": 0.2, "bump_widen_m": 0.5}

# the run-time rules a guided run's controller file switches on where its training left them off
RUN_RULES: dict[str, Any] = {"heed_below_plan_m": 0.05, "lookahead_on_plan": True,
                             "rigid": True, "share_avoidance": True}
# the settings that only steer the robots; the others shape the plan itself
STEERING = ("lookahead_m", "lookahead_clearance_m", "heed_below_plan_m", "heed_within_m",
            "lookahead_on_plan", "rigid", "share_avoidance", "tangent_aim", "barrier_rate",
            "barrier_margin_m")
# yes-or-no settings: NAME=true|false (or 1|0); every one of Guidance's and Replanning's, so a
# new flag parses
_FLAGS = tuple(f.name for cls in (Guidance, Replanning) for f in fields(cls)
               if isinstance(f.default, bool))
# settings that NAME=none switches off
_OPTIONAL = ("heed_below_plan_m", "heed_within_m", "tilt_margin_deg", "hazard_m",
             "detour_check_m")


def _values(flag: str, items: tuple[str, ...] | list[str], valid: list[str]
            ) -> dict[str, Any]:
    """``NAME=VALUE`` items as {NAME: value}: a number, true or false for a yes-or-no
    setting, None for ``NAME=none`` where NAME is one of `_OPTIONAL` (off)."""
    values: dict[str, Any] = {}
    rest = []
    for item in items:
        name, _, text = item.partition("=")
        name, text = name.strip().replace("-", "_"), text.strip().lower()
        if name in _FLAGS and name in valid:
            if text not in ("true", "1", "false", "0"):
                raise SettingError(f"--{flag} {item!r}: the value must be true or false")
            values[name] = text in ("true", "1")
        elif name in _OPTIONAL and name in valid and text == "none":
            values[name] = None
        else:
            rest.append(item)
    return {**name_values(flag, rest, valid), **values}


def parse_guidance(items: tuple[str, ...] | list[str]) -> Guidance:
    """The default `Guidance` with ``NAME=VALUE`` overrides (NAME: one of its fields;
    ``lookahead_on_plan=true|false``, ``heed_below_plan_m=none`` for its default, off,
    ``tilt_margin_deg=none`` for plans blind to the tilt).

    Raises:
        SettingError: For an unknown name or a value `Guidance` refuses.
    """
    values = _values("guidance", items, [f.name for f in fields(Guidance)])
    try:
        return Guidance.from_dict(values)  # it also takes a whole-number float for headings
    except ValueError as exc:
        raise SettingError(f"--guidance: {exc}") from None


def run_guidance(trained: Guidance, items: tuple[str, ...] | list[str] = ()) -> Guidance:
    """What a guided run's controller file steers with: ``trained`` with each rule of
    `RUN_RULES` on where it is off, then ``NAME=VALUE`` changes (NAME one of `STEERING`).

    Raises:
        SettingError: For another name, or a value `Guidance` refuses.
    """
    default = Guidance()
    rules = {k: v for k, v in RUN_RULES.items() if getattr(trained, k) == getattr(default, k)}
    asked = _values("run-guidance", items, list(STEERING))
    if asked.get("rigid") is False and "share_avoidance" not in asked:
        rules.pop("share_avoidance", None)  # shared pushes come with rigid steering only
    values = {**rules, **asked}
    try:
        return replace(trained, **values)  # checked as a new Guidance is
    except ValueError as exc:
        raise SettingError(f"--run-guidance: {exc}") from None


def parse_replanning(items: tuple[str, ...] | list[str], orbital: bool) -> Replanning | None:
    """How a guided run's training episodes re-plan (`testbed.control.replanning`): on the
    orbital world by default as `ORBITAL_REPLANNING`, on the known world not at all;
    ``NAME=VALUE`` items (NAME a setting of `Replanning`: a number, or true or false) change
    those settings and make a known-world run re-plan too; the single item ``none`` trains
    without re-planning.

    Raises:
        SettingError: For an unknown name, a bad value, or ``none`` beside other items.
    """
    if any(i.strip().lower() == "none" for i in items):
        if len(items) > 1:
            raise SettingError("--replanning none cannot go with NAME=VALUE changes")
        return None
    if not items and not orbital:
        return None
    valid = [f.name for f in fields(Replanning) if f.name != "link"]
    try:  # _values refuses most of what replanning_of would (a number < 0, a flag not one)
        return replanning_of({**ORBITAL_REPLANNING, **_values("replanning", items, valid)})
    except ValueError as exc:
        raise SettingError(f"--replanning: {exc}") from None
