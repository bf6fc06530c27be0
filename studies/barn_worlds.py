"""BARN-like worlds into a folder: per seed a PGM, its ROS map_server YAML and a world file.

Each grid is ``navrl.world.barn.clutter`` (cellular automaton, a free way from the bottom
strip to the top one), with ``--pad`` free rows beyond each strip where asked (BARN's robot
starts and ends outside its obstacle field); the world file loads it with the ``map:`` key,
starts the robot in the middle of the bottom strip and pad, facing up, and sends it to the
middle of the top ones. Without a pad the start is 0.375 m from the clutter and from the map's
edge, and in about one world in eight no first step keeps d_col (0.25 m) from both: the
held-out worlds of studies/barn_table.py are drawn so, and count those apart. ``--pad 3``
keeps the start 0.6 m from both.

    python studies/barn_worlds.py OUT --seeds 0-299 --fill 0.5 --smooth 2
    python studies/barn_worlds.py OUT --seeds 5000-5009 --size 40x40 --resolution 0.15
    python studies/barn_worlds.py OUT --seeds 0-299 --pad 3

Seeds name the draws: keep evaluation seeds apart from the ones tuned or trained on.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from navrl.atomic import atomic_write_text
from navrl.world.barn import clutter, map_yaml, write_pgm


def seed_range(text: str) -> range:
    lo, _, hi = text.partition("-")
    return range(int(lo), int(hi or lo) + 1)


def size_of(text: str) -> tuple[int, int]:
    w, _, h = text.lower().partition("x")
    return int(w), int(h or w)


def world_yaml(map_name: str, width_m: float, height_m: float, end_m: float) -> str:
    """A world on the map: start in the middle of the bottom ``end_m`` (strip and pad) facing
    up, goal in the middle of the top one."""
    x = width_m / 2
    return (f"# BARN-like clutter written by studies/barn_worlds.py\n"
            f"map: {map_name}\n"
            f"robot:\n  start: {{x: {x!r}, y: {end_m / 2!r}, heading_deg: 90}}\n"
            f"missions:\n  across: [[{x!r}, {height_m - end_m / 2!r}]]\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder to write into (made if absent)")
    ap.add_argument("--seeds", type=seed_range, default=range(0, 1), help="e.g. 0-299")
    ap.add_argument("--size", type=size_of, default=(30, 30), help="cells, WxH (30x30)")
    ap.add_argument("--resolution", type=float, default=0.15, help="metres per cell")
    ap.add_argument("--fill", type=float, default=0.5, help="initial fill probability")
    ap.add_argument("--smooth", type=int, default=2, help="rounds of the 4-5 rule")
    ap.add_argument("--strip", type=int, default=5,
                    help="rows of the start and goal strips (the start, in the middle of "
                    "the bottom one, must keep d_col from the boundary wall)")
    ap.add_argument("--clearance", type=int, default=2,
                    help="cells the way keeps from clutter")
    ap.add_argument("--pad", type=int, default=0,
                    help="free rows added beyond each strip, outside the clutter field")
    args = ap.parse_args(argv)
    if args.resolution <= 0 or not 0 <= args.fill <= 1 or args.smooth < 0 or args.pad < 0:
        print("barn_worlds: --resolution must be > 0, --fill in [0, 1], --smooth >= 0, "
              "--pad >= 0", file=sys.stderr)
        return 2
    w, h = args.size
    args.out.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        occ = np.pad(clutter(h, w, args.fill, args.smooth, seed, args.strip, args.clearance),
                     ((args.pad, args.pad), (0, 0)))
        stem = f"barn{seed:04d}"
        write_pgm(args.out / f"{stem}.pgm", occ)
        atomic_write_text(args.out / f"{stem}-map.yaml", map_yaml(f"{stem}.pgm",
                                                                  args.resolution))
        atomic_write_text(args.out / f"{stem}.yaml",
                          world_yaml(f"{stem}-map.yaml", w * args.resolution,
                                     occ.shape[0] * args.resolution,
                                     (args.strip + args.pad) * args.resolution))
    print(f"wrote {len(args.seeds)} worlds to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
