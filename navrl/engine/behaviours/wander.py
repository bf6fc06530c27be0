"""Behaviour ``wander``: toward a random goal at the obstacle's speed; a new goal, drawn from the
episode's key, when it reaches one or its move is refused."""

from __future__ import annotations

import numpy as np

from navrl.engine.behaviours.base import Behaviour, seek_goals, seek_goals1
from navrl.kernels import rng as crng
from navrl.world import motions


def wander_goals(lay, keys: np.ndarray, counts: np.ndarray, slots: np.ndarray,
                 bound: np.ndarray) -> np.ndarray:
    """A fresh random-waypoint target per (world, slot) of layout ``lay``: keys (R,), goal
    counts (R, n), slots (n,) or (R, n), bounding radii (R, n) -> (R, n, 2), inside the arena
    by the bound."""
    w, h = lay.arena
    ctr = (counts.astype(np.uint64) << np.uint64(20)) + slots.astype(np.uint64)
    ux = crng.uniform(keys, crng.WANDER, ctr * np.uint64(2))
    uy = crng.uniform(keys, crng.WANDER, ctr * np.uint64(2) + np.uint64(1))
    return np.stack([bound + ux * (w - 2 * bound), bound + uy * (h - 2 * bound)], -1)


def wander_goal1(arena: tuple[float, float], key: int, count: int, slot: int, bound: float
                 ) -> tuple[float, float]:
    """``wander_goals`` for one world and slot, by ``rng.uniform1``."""
    w, h = arena
    ctr = (count << 20) + slot
    ux = crng.uniform1(key, crng.WANDER, ctr * 2)
    uy = crng.uniform1(key, crng.WANDER, ctr * 2 + 1)
    return bound + ux * (w - 2 * bound), bound + uy * (h - 2 * bound)


class Wander(Behaviour):
    """Random waypoints, each drawn from (episode key, the slot's goal count, slot)."""

    rule = motions.WANDER
    rest_stays = True

    def start(self, keys, st) -> None:
        r, n = keys.size, self.slots.size
        st["goal"][:, self.cols] = wander_goals(self.layout, keys, np.zeros((r, n), np.int64),
                                                self.slots, st["bound"][:, self.cols])

    def propose(self, sim, cols):
        return seek_goals(sim, cols)

    def settle(self, sim, step) -> None:
        again = step.arrive | step.blocked if step.refused else step.arrive
        again = again & self.mask
        if not again.any():
            return
        bi, mi = np.nonzero(again)
        sim.goal_count[bi, mi] += 1
        sim.goal[bi, mi] = wander_goals(
            self.layout, sim.keys[bi], sim.goal_count[bi, mi][:, None], mi[:, None],
            sim.bound[bi, mi][:, None])[:, 0]

    # ------------------------------------------------------------------ one world
    def propose1(self, w, nx: list, ny: list, arrive: list) -> None:
        seek_goals1(w, self.slots1, nx, ny, arrive)

    def settle1(self, w, step) -> None:
        arrive, blocked = step.arrive, step.blocked
        for i in self.slots1:
            if arrive[i] or blocked[i]:
                w.goal_count[i] += 1
                w.gx[i], w.gy[i] = wander_goal1(w.arena, w.key, w.goal_count[i], i,
                                                w.bound[i])
                w.sim.goal[0, i] = (w.gx[i], w.gy[i])
                w.sim.goal_count[0, i] = w.goal_count[i]
