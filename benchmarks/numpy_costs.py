"""What the simulator's NumPy idioms cost here, side by side: the measurements behind the choices
in navrl.kernels.geometry.norm2, navrl.kernels.folds and the leading-axis layouts of navrl.engine.sim.

    python benchmarks/numpy_costs.py

Each row times two ways of computing the same values on arrays of the simulator's sizes at
B = 1,024 worlds (best of 5 repeats) and prints their ratio.
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np

from navrl.kernels.folds import min_last
from navrl.kernels.geometry import norm2
from navrl.memory import tune_malloc


def best_us(fn, number: int = 200) -> float:
    """Microseconds per call, best of 5 repeats of ``number`` calls: timed by ``timeit``, whose
    loop adds the least to calls of a few microseconds, with garbage collection off."""
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def main() -> None:
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()
    tune_malloc()
    rng = np.random.default_rng(0)
    x, y = rng.random(37_000), rng.random(37_000)  # (S'=4, B, M=9) wall clearances
    short = rng.random((1024, 8))  # (B, S=8) contact distances
    hits = rng.random((9, 1024, 9)) < 0.01  # (M_j, B, M_i) pair hits
    hits_last = np.ascontiguousarray(np.moveaxis(hits, 0, -1))
    rows = [
        ("length of 37,000 vectors", "np.hypot(x, y)", lambda: np.hypot(x, y),
         "norm2(x, y)", lambda: norm2(x, y)),
        ("min over 8 columns, B=1024", "a.min(-1)", lambda: short.min(-1),
         "min_last(a)", lambda: min_last(short)),
        ("any over 9 obstacles, B=1024", "last axis .any(-1)", lambda: hits_last.any(-1),
         "leading axis .any(0)", lambda: hits.any(0)),
    ]
    print(f"{'what':<30} {'slow way':<20} {'us':>8} {'fast way':<22} {'us':>8} {'ratio':>6}")
    for what, slow_name, slow, fast_name, fast in rows:
        a, b = best_us(slow), best_us(fast)
        print(f"{what:<30} {slow_name:<20} {a:>8.1f} {fast_name:<22} {b:>8.1f} {a / b:>6.1f}")


if __name__ == "__main__":
    main()
