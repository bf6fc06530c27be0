"""Behaviour ``static``: the obstacle stands where the world file (or the draw) puts it.

Static slots are never proposed a move nor tested; they are what the moving ones are tested
against.
"""

from __future__ import annotations

from navrl.engine.behaviours.base import Behaviour
from navrl.world import motions


class Static(Behaviour):
    """Stands still, in both engines."""

    rule = motions.STATIC

    def propose1(self, w, nx: list, ny: list, arrive: list) -> None:
        """Nothing moves (the one-world engine never asks: static slots are not moving)."""
