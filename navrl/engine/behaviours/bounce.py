"""Behaviour ``bounce``: straight on at its velocity; a refused move reflects the velocity off the
arena's edge, or off the nearest blocking wall or obstacle about the contact normal."""

from __future__ import annotations

import math

import numpy as np

from navrl.engine.behaviours.base import Behaviour, columns
from navrl.kernels import rng as crng
from navrl.world import motions

_sqrt = math.sqrt
_hypot = np.hypot  # NumPy's: math's differs in the last bit at times


class Bounce(Behaviour):
    """Velocity: ``motion.heading_deg`` at the obstacle's speed (drawn per episode when null)."""

    rule = motions.BOUNCE
    rest_stays = True

    def start(self, keys, st) -> None:
        cols = self.cols
        u = crng.uniform(keys, crng.HEADING, self.slots[None])
        fixed = self.layout.travel_heading0[cols]
        direction = np.where(np.isnan(fixed), 2 * np.pi * u, fixed)
        st["velocity"][:, cols] = st["speed"][:, cols][..., None] * np.stack(
            [np.cos(direction), np.sin(direction)], -1)

    def propose(self, sim, cols):
        return columns(sim.center, cols) + columns(sim.velocity, cols) * sim.dt, None

    def settle(self, sim, step) -> None:
        """Reflect the velocity of its refused slots (their proposed centres in ``step``)."""
        if not step.refused:
            return
        bw, bm = np.nonzero(step.blocked & self.mask)
        if not bw.size:
            return
        normal = step.blocking_normals(bw, bm)
        normal /= np.maximum(np.hypot(normal[:, 0], normal[:, 1]), 1e-12)[:, None]
        v = sim.velocity[bw, bm]
        vn = (v * normal).sum(-1)
        refl = v - 2 * np.minimum(vn, 0.0)[:, None] * normal
        refl[:, 0] = np.where(step.edge_x[bw, bm], -v[:, 0], refl[:, 0])  # the arena edge wins
        refl[:, 1] = np.where(step.edge_y[bw, bm], -v[:, 1], refl[:, 1])
        sim.velocity[bw, bm] = refl

    # ------------------------------------------------------------------ one world
    def propose1(self, w, nx: list, ny: list, arrive: list) -> None:
        cx, cy, vx, vy, dt = w.cx, w.cy, w.vx, w.vy, w.dt
        for i in self.slots1:
            nx[i] = cx[i] + vx[i] * dt
            ny[i] = cy[i] + vy[i] * dt

    def settle1(self, w, step) -> None:
        blocked = step.blocked
        for i in self.slots1:
            if blocked[i]:
                self._reflect1(w, i, step)

    @staticmethod
    def _reflect1(w, i: int, step) -> None:
        """``settle``'s reflection for slot i, blocked at its proposed centre: the walls
        [(wall, clearance)] and obstacles [(slot, squared distance)] that block it are the
        ones the tests found (``step.walls_of(i)``, ``step.others_of(i)``)."""
        nx, ny = step.nx, step.ny
        px, py, b = nx[i], ny[i], w.bound[i]
        vx, vy = w.vx[i], w.vy[i]
        gap, nrx, nry = math.inf, 0.0, 0.0
        walls, others = step.walls_of(i), step.others_of(i)
        if walls:
            s, d = min(walls, key=lambda sd: (sd[1] - b, sd[0]))
            gap = d - b
            ax, ay, ex, ey, den = w.inner[s]
            u = ((px - ax) * ex + (py - ay) * ey) / den
            u = u if u >= 0.0 else 0.0
            u = u if u <= 1.0 else 1.0
            nrx, nry = px - (ax + u * ex), py - (ay + u * ey)
        if others:
            j, d2 = min(others, key=lambda jd: (jd[1], jd[0]))
            if _sqrt(d2) - b - w.bound[j] < gap:
                nrx, nry = px - nx[j], py - ny[j]
        norm = float(_hypot(nrx, nry))
        norm = norm if norm >= 1e-12 else 1e-12
        nrx, nry = nrx / norm, nry / norm
        vn = vx * nrx + vy * nry
        k = 2 * (vn if vn <= 0.0 else 0.0)
        rx, ry = vx - k * nrx, vy - k * nry
        w.vx[i] = -vx if step.edge_x[i] else rx
        w.vy[i] = -vy if step.edge_y[i] else ry
        w.sim.velocity[0, i] = (w.vx[i], w.vy[i])
        w.velocity_changed(i)
