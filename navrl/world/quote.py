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
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def fmt(x: float) -> str:
    """A computed number (a limit, a sum) in six significant digits: 0.25, 1.1, 204."""
    return f"{x:.6g}"
