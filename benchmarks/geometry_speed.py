"""Calls per second of the three ray kernels at the simulator's sizes (K=21 rays, M=7, S=8)."""

from __future__ import annotations

import argparse

import numpy as np

from navrl.kernels.geometry import ray_boxes, ray_circles, ray_segments

from speed_common import per_second

K, M, S = 21, 7, 8


def worlds(b: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    angles = rng.uniform(-np.pi, np.pi, size=(b, K))
    return {
        "origins": rng.uniform(-5, 5, size=(b, 2)),
        "dirs": np.stack((np.cos(angles), np.sin(angles)), axis=-1),
        "centers": rng.uniform(-5, 5, size=(b, M, 2)),
        "radii": rng.uniform(0.2, 0.8, size=(b, M)),
        "half": rng.uniform(0.2, 0.8, size=(b, M, 2)),
        "headings": rng.uniform(-np.pi, np.pi, size=(b, M)),
        "a": rng.uniform(-5, 5, size=(S, 2)),
        "b": rng.uniform(-5, 5, size=(S, 2)),
    }


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    rng = np.random.default_rng(0)
    print(f"{'B':>6} {'circles/s':>11} {'segments/s':>11} {'boxes/s':>11} {'all three/s':>12}")
    for b in (1, 256, 1024):
        w = worlds(b, rng)
        calls = [
            (ray_circles, (w["origins"], w["dirs"], w["centers"], w["radii"])),
            (ray_segments, (w["origins"], w["dirs"], w["a"], w["b"])),
            (ray_boxes, (w["origins"], w["dirs"], w["centers"], w["half"], w["headings"])),
        ]
        rates = [per_second(lambda: fn(*args), 0.3) for fn, args in calls]
        total = 1.0 / sum(1.0 / r for r in rates)
        print(f"{b:>6} {rates[0]:>11.0f} {rates[1]:>11.0f} {rates[2]:>11.0f} {total:>12.0f}")


if __name__ == "__main__":
    main()
