"""Numbers beside a limit: the printed value never contradicts the verdict."""

from __future__ import annotations

import math

import pytest

from testbed._format import against


@pytest.mark.parametrize(("value", "limit", "text"), [
    (3.004, 3.0, "3.004"),  # over the limit: never "3.00"
    (2.9996, 3.0, "2.9996"),  # under it: never "3.00"
    (3.0, 3.0, "3.00"),  # on it
    (2.51, 3.0, "2.51"),  # far from it: the usual digits
    (1.0000001, 1.0, "1.0000001"),
    (0.2004, 0.2, "0.2004"),
    (math.nextafter(3.0, 4.0), 3.0, repr(math.nextafter(3.0, 4.0))),  # beyond 12 digits
])
def test_against(value: float, limit: float, text: str) -> None:
    assert against(value, limit) == text
    shown = float(against(value, limit))
    assert (shown > limit) == (value > limit) and (shown < limit) == (value < limit)


def test_against_keeps_the_digits_asked_for_and_prints_nan() -> None:
    assert against(1.23456, 3.0, 3) == "1.235"
    assert against(float("nan"), 3.0) == "nan"
