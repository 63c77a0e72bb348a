"""The controllers' wall-time benchmark: medians over repeats, ratios to the first file."""

from __future__ import annotations

import pytest

from _support import bench_module


def test_each_files_median_and_its_ratio_to_the_first() -> None:
    ratios = bench_module("bench_controllers").ratios
    got = ratios({"b.json": [0.2, 0.1, 0.9], "a.json": [0.3, 0.5, 0.1]})
    assert list(got) == ["b.json", "a.json"]  # the first given is the reference
    assert got["b.json"] == (0.2, 1.0)
    assert got["a.json"][0] == 0.3 and got["a.json"][1] == pytest.approx(1.5)
