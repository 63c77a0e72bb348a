"""A benchmark run's rows file: one JSON line per map and per episode, appended as chunks end."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

ROWS = "rows.jsonl"


def read_rows(out: Path) -> list[dict[str, Any]]:
    """The rows a run has written so far (a line cut by a kill is dropped)."""
    path = out / ROWS
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return rows


def append_rows(out: Path, rows: list[dict[str, Any]]) -> None:
    """Add rows to the run's file, synced to disk before returning."""
    with open(out / ROWS, "a", encoding="utf-8") as handle:
        handle.write("".join(json.dumps(r) + "\n" for r in rows))
        handle.flush()
        os.fsync(handle.fileno())


def item_label(item: tuple[str, Any]) -> str:
    """A map's label in the rows: ``seed:5000`` or ``file:/abs/path.toml``."""
    return f"{item[0]}:{item[1]}"


def in_order(rows: list[dict[str, Any]], items: list[tuple[str, Any]]) -> list[dict[str, Any]]:
    """The rows by their maps' order in the run (chunks finish in any order), each map's
    rows in the order they were written."""
    rank = {item_label(item): i for i, item in enumerate(items)}
    of_map = {r["map"]: rank.get(r["item"], len(rank)) for r in rows if r["controller"] == "map"}
    return sorted(rows, key=lambda r: of_map.get(r["map"], len(rank)))
