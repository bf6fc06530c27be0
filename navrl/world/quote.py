"""How world-file values appear in error messages: as the user wrote them, YAML-ish and short."""

from __future__ import annotations

import math
from typing import Any

SHOWN_CHARS = 60  # a longer value is cut with "...", so its message still fits on one line


def show(value: Any, limit: int = SHOWN_CHARS) -> str:
    """A value as the user wrote it, YAML-ish and short."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif value is None:
        text = "null"
    elif isinstance(value, str):
        text = repr(value)
    elif isinstance(value, float):
        text = "nan" if math.isnan(value) else repr(value)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(show(v, limit) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{" + ", ".join(f"{show(k)}: {show(v, limit)}" for k, v in value.items()) + "}"
    elif isinstance(value, int) and abs(value) >= 10**18:
        # a huge integer: its digit count (str() of one past 4,300 digits raises)
        text = f"an integer of {_digits(value)} digits"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def fmt(x: float) -> str:
    """A computed number (a limit, a sum) in six significant digits: 0.25, 1.1, 204."""
    return f"{x:.6g}"


def _digits(n: int) -> int:
    """Decimal digits of |n| (n != 0), without converting it to a string."""
    n = abs(n)
    d = max(1, int(n.bit_length() * 0.30102999566398120))
    while 10**d <= n:
        d += 1
    while d > 1 and 10 ** (d - 1) > n:
        d -= 1
    return d
