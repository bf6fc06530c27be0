"""Shared vocabulary: the six actions, the goal-seeking move, sensor sectors, state classes."""

from __future__ import annotations

import math

import numpy as np

#: The paper's action set A (Eq. 2), in this order everywhere (network outputs, CSV, gym).
ACTION_NAMES: tuple[str, ...] = ("F", "L30", "L60", "R30", "R60", "B")
NUM_ACTIONS = len(ACTION_NAMES)

#: Not a network output: the Safe-State rule "turn straight to the waypoint, move one step".
GOAL = NUM_ACTIONS
GOAL_NAME = "G"

#: Turn per action [deg], positive = left (counter-clockwise); G turns by the target bearing.
ACTION_TURN_DEG = np.array([0.0, 30.0, 60.0, -30.0, -60.0, 0.0])
#: Travel per action in units of the step length L; B reverses.
ACTION_TRAVEL = np.array([1.0, 1.0, 1.0, 1.0, 1.0, -1.0])

#: The forward actions F, L30, L60, R30, R60 (every action but B), as action ids.
FORWARD_ACTIONS = np.arange(5)
#: The action B: one step straight back.
BACK = ACTION_NAMES.index("B")
_FORWARD_TURNS = np.radians(ACTION_TURN_DEG[FORWARD_ACTIONS])


def nearest_forward_action(angle: np.ndarray) -> np.ndarray:
    """(B,) angles [rad] -> the forward action whose turn is nearest each (by the wrapped
    difference; a tie goes to the first in F, L30, L60, R30, R60 order): beyond 60 deg, the
    sharpest turn that way."""
    gap = np.abs((angle[:, None] - _FORWARD_TURNS + math.pi) % (2 * math.pi) - math.pi)
    return FORWARD_ACTIONS[gap.argmin(-1)]


#: The paper's seven range sensors, right to left: sector i is centred at -90 + 30 i deg from
#: the heading, so sector FRONT_SECTOR looks straight ahead.
SECTORS = 7
SECTOR_SPACING_DEG = 30.0
SECTOR_CENTRES_DEG = -90.0 + SECTOR_SPACING_DEG * np.arange(SECTORS)
FRONT_SECTOR = SECTORS // 2
SECTOR_CENTRES_DEG.setflags(write=False)

# State classes, as small ints in arrays.
SS, CS, DS, WS, FS = 0, 1, 2, 3, 4
CLASS_NAMES: tuple[str, ...] = ("SS", "CS", "DS", "WS", "FS")

# Episode outcomes.
RUNNING, SUCCESS, COLLISION, TIMEOUT = 0, 1, 2, 3
OUTCOME_NAMES: tuple[str, ...] = ("running", "success", "collision", "timeout")


def action_name(a: int) -> str:
    return GOAL_NAME if a == GOAL else ACTION_NAMES[a]
