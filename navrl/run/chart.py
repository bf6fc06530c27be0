"""Terminal charts as plain strings: total reward per episode with its least-squares trend
line (the paper's Fig. 5)."""

from __future__ import annotations

import numpy as np


def trend(values) -> tuple[float, float]:
    """Least-squares line through (episode, value) with episodes numbered 1..n:
    (slope, intercept)."""
    y = np.asarray(values, float)
    if y.size == 0:
        return 0.0, 0.0
    if y.size == 1:
        return 0.0, float(y[0])
    x = np.arange(1, y.size + 1, dtype=float)
    xm, ym = x.mean(), y.mean()
    slope = float(((x - xm) * (y - ym)).sum() / ((x - xm) ** 2).sum())
    return slope, float(ym - slope * xm)


def reward_chart(values, width: int = 72, height: int = 15, title: str = "total reward",
                 first_episode: int = 1) -> str:
    """Scatter of ``values`` (one per episode) with the trend line: '*' episodes, '-' trend,
    '+' where both fall in one cell. Columns bin consecutive episodes when there are more
    episodes than columns."""
    y = np.asarray(values, float)
    n = y.size
    if n == 0:
        return f"{title}: no episodes"
    slope, icpt = trend(y)
    x = np.arange(1, n + 1)
    line = slope * x + icpt
    lo, hi = float(min(y.min(), line.min())), float(max(y.max(), line.max()))
    if hi - lo < 1e-12:
        lo, hi = lo - 1.0, hi + 1.0
    cols = min(width, n)
    col = ((x - 1) * cols // n).astype(int)
    row = lambda v: np.clip(((hi - v) / (hi - lo) * (height - 1)).round().astype(int),  # noqa
                            0, height - 1)
    grid = [[" "] * cols for _ in range(height)]
    for c, r in zip(col, row(y)):
        grid[r][c] = "*"
    for c in range(cols):
        centre = line[col == c].mean()
        r = int(row(np.array([centre]))[0])
        grid[r][c] = "+" if grid[r][c] == "*" else "-"
    labels = [f"{hi - (hi - lo) * i / (height - 1):8.2f} |" for i in range(height)]
    body = "\n".join(lab + "".join(g) for lab, g in zip(labels, grid))
    last = first_episode + n - 1
    axis = " " * 9 + "+" + "-" * cols
    ticks = " " * 10 + f"{first_episode}".ljust(max(cols - len(str(last)), 1)) + f"{last}"
    head = f"{title} per episode ({n} episodes); trend slope {slope:+.4f} per episode"
    return "\n".join([head, body, axis, ticks])
