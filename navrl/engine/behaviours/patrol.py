"""Behaviour ``patrol``: its listed points in a loop at the obstacle's speed. It never turns
away: where its move is refused it waits (and ``keeps_course`` lets a slower obstacle ahead
of it move on, see ``base.held``)."""

from __future__ import annotations

import numpy as np

from navrl.engine.behaviours.base import Behaviour, seek_goals, seek_goals1
from navrl.world import motions


class Patrol(Behaviour):
    """Goal: the listed point ``patrol_index``; the next one once it is reached."""

    rule = motions.PATROL
    keeps_course = True
    rest_stays = True

    def propose(self, sim, cols):
        return seek_goals(sim, cols)

    def settle(self, sim, step) -> None:
        nxt = step.arrive & self.mask
        if step.refused:
            nxt &= ~step.blocked
        if not nxt.any():
            return
        bi, mi = np.nonzero(nxt)
        lay = self.layout
        k = (sim.patrol_index[bi, mi] + 1) % lay.patrol_count[mi]
        sim.patrol_index[bi, mi] = k
        sim.goal[bi, mi] = lay.patrol_points[mi, k]

    # ------------------------------------------------------------------ one world
    def propose1(self, w, nx: list, ny: list, arrive: list) -> None:
        seek_goals1(w, self.slots1, nx, ny, arrive)

    def settle1(self, w, step) -> None:
        arrive, blocked = step.arrive, step.blocked
        for i in self.slots1:
            if arrive[i] and not blocked[i]:
                k = (w.patrol_index[i] + 1) % w.patrol_count[i]
                w.patrol_index[i] = k
                w.gx[i], w.gy[i] = w.patrol_points[i][k]
                w.sim.goal[0, i] = (w.gx[i], w.gy[i])
                w.sim.patrol_index[0, i] = k
