"""Scenario documents (the parsed TOML's dicts) written back as TOML text."""

from __future__ import annotations

import json
from typing import Any


def _value(v: Any) -> str:
    """A TOML value: booleans, numbers (inf and nan included), strings, lists of them; NumPy
    scalars and arrays as the Python values they hold."""
    if hasattr(v, "tolist"):  # NumPy scalars and arrays
        v = v.tolist()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(float(v))  # TOML spells inf, -inf and nan as Python does
    if isinstance(v, str):
        # JSON's escapes are TOML's; DEL is a control character TOML wants escaped too
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as a TOML value")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def to_toml(doc: dict[str, Any]) -> str:
    """TOML text that `tomllib` reads back as ``doc`` (tables, arrays of tables, values).

    Keys must be bare TOML keys (letters, digits, ``_`` and ``-``), as scenario keys are.
    """
    lines: list[str] = []

    def table(prefix: str, body: dict[str, Any]) -> None:
        if prefix:
            lines.append(f"[{prefix}]")
        lines.extend(f"{k} = {_value(v)}" for k, v in body.items()
                     if not isinstance(v, dict) and not _is_table_array(v))
        for k, v in body.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                table(name, v)
            elif _is_table_array(v):
                for item in v:
                    lines.append(f"[[{name}]]")
                    lines.extend(f"{ik} = {_value(iv)}" for ik, iv in item.items())

    table("", doc)
    return "\n".join(lines) + "\n"
