"""What stepping B worlds at once will cost in memory, measured before it is asked for.

A step's temporaries grow with the worlds times the rays times the shapes a ray is tested
against (and the obstacle pairs), with constants that differ between layouts and the skip
tests that cut them. Rather than model them, a command about to step B worlds measures the
build, reset and a few steps of a probe batch under ``tracemalloc`` (NumPy reports its buffers
to it) and scales the peak by B. The fixed part (the layout, the tour graph) is counted once
per probe world, so the estimate errs high, the more the fewer worlds are probed.

Every batch is measured, first on SMALL_PROBE worlds (B's own engine when B is smaller): a
world with many rays and moving obstacles can need a hundred MiB, so that no batch size is
safe without a look, and a probe of PROBE_WORLDS could itself not fit. A batch that fits by
that high estimate goes ahead; one that does not is measured again on PROBE_WORLDS worlds
when so many fit by the first measure, and refused in one line, before anything is built,
when the better measure still leaves it over HEADROOM of the memory the machine has available.
"""

from __future__ import annotations

import os
import tracemalloc

import numpy as np

from navrl.engine.env import VecEnv
from navrl.errors import NavrlError
from navrl.world.schema import World

PROBE_WORLDS = 256  # big enough that the per-world part dominates the fixed part
SMALL_PROBE = 4  # the first probe: the batched engine (one world runs the one-world engine)
PROBE_STEPS = 3
HEADROOM = 0.8  # of the available memory a batch may plan to use


def peak_step_bytes(world: World, worlds: int, steps: int = PROBE_STEPS) -> int:
    """The traced peak of building ``worlds`` worlds, a reset and ``steps`` random steps
    (above what was traced before, when tracemalloc is already running: its peak is reset)."""
    outer = tracemalloc.is_tracing()
    if outer:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
    else:
        tracemalloc.start()
        base = 0
    try:
        env = VecEnv(world, worlds, seed=0)
        env.reset()
        actions = np.random.default_rng(0).integers(0, 6, worlds)
        for _ in range(steps):
            env.step(actions)
        del env
        return tracemalloc.get_traced_memory()[1] - base
    finally:
        if not outer:
            tracemalloc.stop()


def bytes_per_world(world: World, probe: int = PROBE_WORLDS) -> float:
    """The traced peak of a batch of ``probe`` worlds of ``world``, per world."""
    return max(peak_step_bytes(world, probe) / probe, 1.0)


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
    available memory (see the module's docstring); machines that do not say are let through."""
    free = available_bytes()
    if free is None:
        return
    budget = HEADROOM * free
    probe = min(worlds, SMALL_PROBE)
    per_world = bytes_per_world(world, probe)
    if per_world * worlds <= budget:
        return
    if worlds > PROBE_WORLDS and per_world * PROBE_WORLDS <= budget:
        probe = PROBE_WORLDS
        per_world = bytes_per_world(world, probe)
    need = per_world * worlds
    if need <= budget:
        return
    fit = int(budget / per_world)
    what = f"use {option} {fit} or fewer" if fit >= 1 else \
        "not even one world fits: fewer rays or obstacles"
    raise NavrlError(f"{option} {worlds} on {world.source} would need about "
                     f"{need / 2**30:.1f} GiB per step ({per_world / 2**20:.2f} MiB a "
                     f"world, measured on {probe}); {free / 2**30:.1f} GiB are "
                     f"available: {what}")
