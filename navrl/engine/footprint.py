"""What stepping B worlds at once will cost in memory, measured before it is asked for.

A step's temporaries grow with the worlds times the rays times the shapes a ray is tested
against (and the obstacle pairs), with constants that differ between layouts and the skip
tests that cut them. Rather than model them, a command about to step many worlds measures the
build, reset and a few steps of a probe batch under ``tracemalloc`` (NumPy reports its buffers
to it) and scales the peak by the batch size: the fixed part (the layout, the tour graph) is
counted once per probe world, so the estimate errs high for small worlds, by little at large
B. The result is compared with the memory the machine has available, and a batch that cannot
fit is refused in one line before anything is built.
"""

from __future__ import annotations

import os
import tracemalloc

import numpy as np

from navrl.engine.env import VecEnv
from navrl.errors import NavrlError
from navrl.world.schema import World

PROBE_WORLDS = 256  # big enough that the per-world part dominates the fixed part
PROBE_STEPS = 3
CHECK_FROM = 512  # smaller batches are not probed: a.yaml needs about 8 KB a world
HEADROOM = 0.8  # of the available memory a batch may plan to use


def peak_step_bytes(world: World, worlds: int, steps: int = PROBE_STEPS) -> int:
    """The traced peak of building ``worlds`` worlds, a reset and ``steps`` random steps."""
    tracemalloc.start()
    try:
        env = VecEnv(world, worlds, seed=0)
        env.reset()
        actions = np.random.default_rng(0).integers(0, 6, worlds)
        for _ in range(steps):
            env.step(actions)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def bytes_per_world(world: World) -> float:
    """The traced peak of a PROBE_WORLDS batch of ``world``, per world."""
    return max(peak_step_bytes(world, PROBE_WORLDS) / PROBE_WORLDS, 1.0)


def available_bytes() -> int | None:
    """The memory the system reports as available (Linux: MemAvailable), or None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_worlds_fit(world: World, worlds: int, option: str = "--worlds") -> None:
    """NavrlError, in one line, when ``worlds`` worlds of ``world`` would not fit in the
    available memory; batches under CHECK_FROM and machines that do not say are let through."""
    if worlds < CHECK_FROM:
        return
    free = available_bytes()
    if free is None:
        return
    per_world = bytes_per_world(world)
    need = per_world * worlds
    if need > HEADROOM * free:
        fit = max(1, int(HEADROOM * free / per_world))
        raise NavrlError(f"{option} {worlds} on {world.source} would need about "
                         f"{need / 2**30:.1f} GiB per step ({per_world / 2**20:.2f} MiB a "
                         f"world, measured on {PROBE_WORLDS}); {free / 2**30:.1f} GiB are "
                         f"available: use {option} {fit} or fewer")
