"""Learning curves of run folders as one picture, drawn with matplotlib (``navrl[plot]``).

Four panels, every run overlaid in its own colour: total reward per episode with its
least-squares trend line (the paper's Fig. 5), rolling success and collision rates, the mean
loss and the exploration value per episode, and the greedy validation success over env steps
(from ``validation.csv``, when the run validated). The legend names each run's folder, seed
and preset (read from its ``summary.json`` and ``config.yaml``).

matplotlib is imported only inside ``matplotlib_figure``, so this module imports without it;
a missing extra is one NavrlError naming what to install.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navrl.atomic import write_output
from navrl.errors import NavrlError
from navrl.run.catalog import matching_preset
from navrl.run.chart import trend
from navrl.run.rundir import RUN_FILE_BYTES, read_run_file
from navrl.world.loader import read_yaml_file

INSTALL = "pip install 'navrl[plot]'"


def matplotlib_figure(**kwargs):
    """A matplotlib Figure with the Agg canvas (no pyplot, no display, no global state)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:
        if exc.name and exc.name.split(".")[0] == "PIL":
            raise NavrlError("matplotlib needs pillow, which is not installed: "
                             "pip install pillow") from None
        raise NavrlError(f"pictures need matplotlib, which is not installed: {INSTALL}") \
            from None
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


@dataclass
class Run:
    """What a run folder's files say, as columns."""

    folder: Path
    label: str
    episode: np.ndarray  # (E,) episode numbers, 1-based
    total_reward: np.ndarray  # (E,)
    outcome: list[str]  # (E,) success / collision / timeout
    mission: list[str]  # (E,) the mission each episode ran
    mean_loss: np.ndarray  # (E,) nan where the episode made no update
    explore: np.ndarray  # (E,)
    validation: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    # mission -> (env steps, success rate), from validation.csv


def _floats(rows: list[dict], key: str) -> np.ndarray:
    def one(v: str | None) -> float:
        try:
            return float(v) if v not in (None, "") else float("nan")
        except ValueError:
            return float("nan")
    return np.array([one(r.get(key)) for r in rows], float)


def _csv_rows(path: Path) -> list[dict]:
    """The rows of a run folder's CSV, read through the bounded reader (a FIFO or a device
    there is refused, not waited on)."""
    try:
        text = read_run_file(path, None).decode("utf-8")
        return list(csv.DictReader(io.StringIO(text, newline="")))
    except (UnicodeDecodeError, csv.Error) as exc:
        raise NavrlError(f"{path}: cannot read ({exc})") from None


def _number_column(path: Path, rows: list[dict], key: str, kind: type = float) -> list:
    """Column ``key`` as numbers of ``kind``; a row where it is empty, missing or not a
    number is one NavrlError naming the file, the line and the column."""
    out = []
    for line, row in enumerate(rows, start=2):  # line 1 is the header
        value = row.get(key)
        try:
            number = kind(value) if value not in (None, "") else None
        except ValueError:
            number = None
        if number is None or (kind is float and not np.isfinite(number)):
            what = "is empty" if value in (None, "") else f"is {value!r}"
            raise NavrlError(f"{path}: line {line}: {key} {what}; expected "
                             f"{'an integer' if kind is int else 'a finite number'}")
        out.append(number)
    return out


def _run_data(path: Path, kind: str, parse) -> object | None:
    """What ``parse`` makes of a run-folder file (None when it is not there): a mapping,
    else one NavrlError naming the file."""
    try:
        data = parse(path)
    except FileNotFoundError:
        return None
    if data is not None and not isinstance(data, dict):
        raise NavrlError(f"{path}: holds {type(data).__name__}; expected a {kind} mapping")
    return data


def _json(path: Path):
    try:
        return json.loads(read_run_file(path))
    except (ValueError, RecursionError) as exc:
        raise NavrlError(f"{path}: not JSON ({' '.join(str(exc).split())[:200]})") from None


def _yaml(path: Path):
    if not os.path.lexists(path):
        raise FileNotFoundError(path)
    return read_yaml_file(str(path), "run config", "missions", RUN_FILE_BYTES)


def run_label(folder: Path) -> str:
    """``folder: seed S, preset P`` from the run's summary.json and config.yaml, as far as they
    say (a file that is not there says nothing; one that is damaged is a NavrlError)."""
    parts = []
    summary = _run_data(folder / "summary.json", "JSON", _json) or {}
    config = _run_data(folder / "config.yaml", "YAML", _yaml)
    train = (config or {}).get("train")
    seed = summary.get("seed", train.get("seed") if isinstance(train, dict) else None)
    if seed is not None:
        parts.append(f"seed {seed}")
    preset = matching_preset(config) if config else None
    if preset or summary.get("profile"):
        parts.append(f"{preset or summary['profile']}")
    return f"{folder.name}: {', '.join(parts)}" if parts else folder.name


def read_run(folder: str | Path) -> Run:
    """A run folder's episodes.csv (and validation.csv when there is one)."""
    folder = Path(folder)
    episodes = folder / "episodes.csv"
    if not folder.is_dir():
        raise NavrlError(f"{folder}: no such run folder")
    if not os.path.lexists(episodes):
        raise NavrlError(f"{folder}: no episodes.csv (not a run folder of navrl train?)")
    rows = _csv_rows(episodes)
    missing = [k for k in ("episode", "total_reward", "outcome") if rows and k not in rows[0]]
    if missing:
        raise NavrlError(f"{episodes}: no column {', '.join(missing)}")
    numbers = _number_column(episodes, rows, "episode", int)
    rewards = _number_column(episodes, rows, "total_reward")
    order = sorted(range(len(rows)), key=numbers.__getitem__)
    rows = [rows[i] for i in order]
    run = Run(folder, run_label(folder), np.array([numbers[i] for i in order], float),
              np.array([rewards[i] for i in order], float),
              [r["outcome"] or "" for r in rows], [r.get("mission") or "" for r in rows],
              _floats(rows, "mean_loss"), _floats(rows, "explore"))
    val = folder / "validation.csv"
    if os.path.lexists(val):
        vrows = _csv_rows(val)
        for mission in sorted({r.get("mission") or "" for r in vrows}):
            mine = [r for r in vrows if (r.get("mission") or "") == mission]
            run.validation[mission] = (_floats(mine, "env_steps"), _floats(mine, "success_rate"))
    return run


def rolling_rate(hits: np.ndarray, window: int) -> np.ndarray:
    """(E,) bool -> (E,) the share of hits over the last ``window`` episodes (fewer at the
    start)."""
    window = min(window, max(hits.size, 1))  # a longer window is the whole run (and fits int64)
    c = np.concatenate([[0.0], np.cumsum(hits, dtype=float)])
    i = np.arange(1, hits.size + 1)
    lo = np.maximum(0, i - window)
    return (c[i] - c[lo]) / (i - lo)


def mission_starts(run: Run) -> list[tuple[float, str]]:
    """(episode, mission) where the run's mission changes (the protocol's A -> B)."""
    return [(float(run.episode[i]), m) for i, m in enumerate(run.mission)
            if i and m != run.mission[i - 1]]


def _mark_missions(ax, runs: list[Run]) -> None:
    for episode, mission in sorted({s for r in runs for s in mission_starts(r)}):
        ax.axvline(episode - 0.5, color="0.5", lw=1, ls=":")
        ax.annotate(f"mission {mission}", (episode - 0.5, 1), xycoords=("data", "axes fraction"),
                    xytext=(3, -12), textcoords="offset points", fontsize=7, color="0.4")


def figure(runs: list[Run], window: int = 50):
    """The four panels for ``runs`` (one colour per run)."""
    fig = matplotlib_figure(figsize=(12, 8.5))
    axes = fig.subplots(2, 2)
    (ax_reward, ax_rate), (ax_loss, ax_val) = axes
    ax_explore = ax_loss.twinx()
    colours = [f"C{i % 10}" for i in range(len(runs))]
    for run, colour in zip(runs, colours):
        n = run.episode.size
        if not n:
            continue
        slope, icpt = trend(run.total_reward)
        x = np.arange(1, n + 1)
        ax_reward.plot(run.episode, run.total_reward, ".", ms=3, alpha=0.45, color=colour)
        ax_reward.plot(run.episode, slope * x + icpt, "-", lw=2, color=colour,
                       label=f"{run.label} (trend {slope:+.4f}/episode)")
        outcomes = np.array(run.outcome)
        ax_rate.plot(run.episode, rolling_rate(outcomes == "success", window), "-",
                     color=colour, label=f"{run.label}: success")
        ax_rate.plot(run.episode, rolling_rate(outcomes == "collision", window), "--",
                     color=colour, label=f"{run.label}: collision")
        loss = run.mean_loss
        if np.isfinite(loss).any():
            ax_loss.plot(run.episode, loss, "-", lw=1, color=colour, label=f"{run.label}: loss")
        ax_explore.plot(run.episode, run.explore, ":", lw=1.5, color=colour,
                        label=f"{run.label}: exploration")
        for k, (mission, (steps, success)) in enumerate(run.validation.items()):
            ax_val.plot(steps, success, marker="o", ms=3, color=colour,
                        ls=["-", "--", "-.", ":"][k % 4],
                        label=f"{run.label}: mission {mission}" if mission else run.label)
    ax_reward.set(title="total reward per episode, least-squares trend (Fig. 5)",
                  xlabel="episode", ylabel="total reward")
    _mark_missions(ax_reward, runs)
    ax_rate.set(title=f"success (solid) and collision (dashed), last {window} episodes",
                xlabel="episode", ylabel="rate", ylim=(-0.02, 1.02))
    ax_loss.set(title="mean loss (solid) and exploration (dotted) per episode",
                xlabel="episode", ylabel="mean loss")
    ax_explore.set_ylabel("exploration")
    if any(np.isfinite(r.mean_loss).any() and (r.mean_loss[np.isfinite(r.mean_loss)] > 0).all()
           for r in runs):
        ax_loss.set_yscale("log")
    ax_val.set(title="greedy validation success (validation.csv)", xlabel="env steps",
               ylabel="success rate", ylim=(-0.02, 1.02))
    if not any(r.validation for r in runs):
        ax_val.text(0.5, 0.5, "no validation.csv in these runs\n(train.validate_every)",
                    ha="center", va="center", transform=ax_val.transAxes, color="0.4")
    for ax in (ax_reward, ax_rate, ax_val):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    handles = ax_loss.get_legend_handles_labels()[0] + ax_explore.get_legend_handles_labels()[0]
    if handles:
        ax_loss.legend(handles=handles, fontsize=7, loc="upper right")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def reward_figure(runs: list[Run]):
    """Only the first panel, larger: the paper's Fig. 5 for ``runs``."""
    fig = matplotlib_figure(figsize=(8, 4.8))
    ax = fig.add_subplot()
    for i, run in enumerate(runs):
        slope, icpt = trend(run.total_reward)
        x = np.arange(1, run.episode.size + 1)
        ax.plot(run.episode, run.total_reward, ".", ms=3, alpha=0.5, color=f"C{i % 10}")
        ax.plot(run.episode, slope * x + icpt, "-", lw=2, color=f"C{i % 10}",
                label=f"{run.label} (trend {slope:+.4f}/episode)")
    ax.set(title="total reward per episode with its least-squares trend line",
           xlabel="episode", ylabel="total reward")
    _mark_missions(ax, runs)
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def save(runs: list[Run], path: str | Path, window: int = 50, dpi: int = 100,
         reward_only: bool = False) -> None:
    """Write the picture of ``runs`` to ``path`` (PNG, or any format matplotlib writes by
    its suffix: .svg, .pdf)."""
    suffix = Path(path).suffix.lower().lstrip(".") or "png"
    fig = reward_figure(runs) if reward_only else figure(runs, window)
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format=suffix, dpi=dpi)
    except ValueError as exc:  # an unknown format
        raise NavrlError(f"{path}: {exc}") from None
    write_output(path, buf.getvalue())


__all__ = ["Run", "read_run", "run_label", "rolling_rate", "figure", "reward_figure", "save",
           "matplotlib_figure", "INSTALL"]
