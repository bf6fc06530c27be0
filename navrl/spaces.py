"""Shared vocabulary: the six actions, the goal-seeking move, and the five state classes."""

from __future__ import annotations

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

# State classes, as small ints in arrays.
SS, CS, DS, WS, FS = 0, 1, 2, 3, 4
CLASS_NAMES: tuple[str, ...] = ("SS", "CS", "DS", "WS", "FS")

# Episode outcomes.
RUNNING, SUCCESS, COLLISION, TIMEOUT = 0, 1, 2, 3
OUTCOME_NAMES: tuple[str, ...] = ("running", "success", "collision", "timeout")


def action_name(a: int) -> str:
    return GOAL_NAME if a == GOAL else ACTION_NAMES[a]
