"""What many tests share: the repository's paths and small worlds built in memory.

Tests find files through ``ROOT`` (never the working directory), so ``pytest`` runs from any
folder.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml

from navrl.world.loader import parse_world

ROOT = Path(__file__).resolve().parent.parent
WORLDS = ROOT / "worlds"
WEIGHTS = WORLDS / "weights"

ROOM = {
    "arena": {"width": 10, "height": 10},
    "walls": [{"start": [5, 2], "end": [5, 6]}],
    "obstacles": [
        {"shape": "cylinder", "center": [7, 7], "radius": 0.5},
        {"shape": "box", "center": [3, 7], "size": [1.0, 0.6], "heading_deg": 30},
    ],
    "dynamic": {"random": {"count": 4, "speed": [0.1, 0.3]}},
    "robot": {"start": {"x": 1, "y": 1, "heading_deg": 0}},
    "missions": {"A": [[8, 2], [8, 8], [2, 8]], "B": [[2, 8]]},
}


def make_world(overrides: dict | None = None, base: dict = ROOM):
    data = copy.deepcopy(base)
    for key, value in (overrides or {}).items():
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return parse_world(data, "<test>")


def room_file(tmp_path) -> str:
    """ROOM written as a world file; its path."""
    path = tmp_path / "room.yaml"
    path.write_text(yaml.safe_dump(ROOM))
    return str(path)


# a 6 m room with two slow wanderers, six short episodes: runs that take a second or two
SMALL_ROOM = {
    "arena": {"width": 6, "height": 6},
    "dynamic": {"random": {"count": 2, "speed": [0.1, 0.2]}},
    "robot": {"start": {"x": 1, "y": 1, "heading_deg": 45}},
    "missions": {"hop": [[5, 5], [1, 5]]},
    "episode": {"step_cap": 40},
    "train": {"episodes": 6, "checkpoint_every": 2},
}


def small_room(**over):
    return make_world(over, base=SMALL_ROOM)


class StopAfter:
    """should_stop that says yes on its n-th call (one call per environment step)."""

    def __init__(self, n: int):
        self.n, self.calls = n, 0

    def __call__(self) -> bool:
        self.calls += 1
        return self.calls > self.n


def run_navrl(argv, capsys):
    """Run the console entry point in-process: (exit code, stdout, stderr)."""
    from navrl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    out = capsys.readouterr()
    return exc.value.code or 0, out.out, out.err


# CrowdNav's rules on one pedestrian (tests/engine/test_crowd_rules.py, run/test_crowd_eval.py):
# a robot at (5, 10) heading for (5, 18); one pedestrian of radius 0.3 walking down at 1 m/s
CROSSING = {
    "arena": {"width": 10, "height": 20, "boundary_walls": False},
    "dynamic": {"obstacles": [{"shape": "cylinder", "center": [5, 17], "radius": 0.3,
                               "motion": {"kind": "bounce", "speed": 1.0,
                                          "heading_deg": -90}}]},
    "robot": {"radius": 0.3, "kinematics": "holonomic", "start": {"x": 5, "y": 10,
                                                                  "heading_deg": 90}},
    "thresholds": {"d_col": 0.3, "d_win": 0.3},
    "episode": {"dt": 0.25, "collision": "swept", "time_limit": 25, "step_cap": 1000},
    "missions": {"A": [[5, 18]]},
}


def crossing(**overrides):
    """CROSSING with dotted-key overrides."""
    return make_world(overrides, CROSSING)


def passing_world():
    """The pedestrian passes 0.75 m beside a robot that stands still; the time limit 10 s."""
    beside = {"dynamic.obstacles": [{"shape": "cylinder", "center": [5.75, 17], "radius": 0.3,
                                     "motion": {"kind": "bounce", "speed": 1.0,
                                                "heading_deg": -90}}],
              "episode.time_limit": 10.0}
    return crossing(**beside)


def passing_by_hand():
    """The danger steps k and their gaps: the segment of step k spans y from 7 - 0.25 k to
    7 - 0.25 (k + 1) at x = 0.75, so its nearest point to the robot is at min |y|."""
    gaps = {}
    for k in range(36):
        y0, y1 = 7 - 0.25 * k, 7 - 0.25 * (k + 1)
        near = 0.0 if y1 <= 0 <= y0 else min(abs(y0), abs(y1))
        gap = math.hypot(0.75, near) - 0.6
        if gap < 0.2:
            gaps[k] = gap
    return gaps


def run_files(out) -> dict[str, bytes]:
    """Every file of run folder ``out`` by name, but timing.json (wall time): what two runs
    with the same bytes share."""
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.name != "timing.json"}
