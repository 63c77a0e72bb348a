"""Numbers printed beside a limit, with enough digits that value and verdict never disagree."""

from __future__ import annotations

import math

MAX_DIGITS = 12  # decimals at most (a float has about 16 significant digits)


def against(value: float, limit: float, digits: int = 2) -> str:
    """``value`` with ``digits`` decimals, or more where fewer would round it onto the other
    side of ``limit``, or onto ``limit`` itself (3.004 against 3 is "3.004", not "3.00";
    2.9996 is "2.9996", not "3.00"; 3.0 exactly is "3.00").

    A NaN or infinite value prints as Python prints it.
    """
    if not math.isfinite(value):
        return f"{value}"
    for d in range(digits, MAX_DIGITS + 1):
        text = f"{value:.{d}f}"
        shown = float(text)
        same_side = (shown > limit) == (value > limit) and (shown < limit) == (value < limit)
        if same_side:
            return text
    return repr(float(value))
