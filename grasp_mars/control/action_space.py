"""The one mapping between the policies' normalised actions and metres, and the gripper command.

An action is ``(x, y, z, gripper)`` per waypoint (``ACTION_DIM``). A normalised hand target
``a in [-1, 1]^3`` maps affinely onto the action volume ``[ACTION_LOW_WS_M, ACTION_HIGH_WS_M]``
in the workspace frame; adding the workspace origin gives the world frame. The action volume is
the 30 cm workspace cube plus, along -y, the strip over the target box, so that the carry and
place phases of a sequence can reach the box.

The gripper command is normalised too: > 0 closed, <= 0 open. The executor opens or closes the
gripper at the waypoints where the command changes (:mod:`grasp_mars.control.executor`);
:func:`schedule_commands` is the 4-phase sequence's command (closed from waypoint 7, the grasp,
open again from 15, over the box), the one the gripper followed by waypoint index before the
command was part of the action.
"""

from __future__ import annotations

import numpy as np

from grasp_mars.constants import (
    ACTION_HIGH_WS_M,
    ACTION_LOW_WS_M,
    GRIPPER_CLOSE,
    GRIPPER_CLOSE_AFTER,
    GRIPPER_OPEN,
    GRIPPER_OPEN_AFTER,
    HAND_DIM,
    HORIZON,
    WORKSPACE_ORIGIN_WORLD_M,
)

_LOW = np.asarray(ACTION_LOW_WS_M)
_HIGH = np.asarray(ACTION_HIGH_WS_M)
_ORIGIN = np.asarray(WORKSPACE_ORIGIN_WORLD_M)


def normalised_to_workspace(a: np.ndarray) -> np.ndarray:
    """``(..., 3)`` normalised targets -> ``(..., 3)`` metres in the workspace frame."""
    return _LOW + (np.asarray(a, dtype=np.float64) + 1.0) * 0.5 * (_HIGH - _LOW)


def workspace_to_normalised(p_ws_m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`normalised_to_workspace`."""
    return 2.0 * (np.asarray(p_ws_m, dtype=np.float64) - _LOW) / (_HIGH - _LOW) - 1.0


def workspace_to_world(p_ws_m: np.ndarray) -> np.ndarray:
    return np.asarray(p_ws_m, dtype=np.float64) + _ORIGIN


def world_to_workspace(p_world_m: np.ndarray) -> np.ndarray:
    return np.asarray(p_world_m, dtype=np.float64) - _ORIGIN


def normalised_to_world(a: np.ndarray) -> np.ndarray:
    return workspace_to_world(normalised_to_workspace(a))


def world_to_normalised(p_world_m: np.ndarray) -> np.ndarray:
    return workspace_to_normalised(world_to_workspace(p_world_m))


def gripper_closed(commands: np.ndarray) -> np.ndarray:
    """Bool array: where a gripper command (the action's last column) means closed."""
    return np.asarray(commands) > 0.0


def schedule_commands(
    close_after: int = GRIPPER_CLOSE_AFTER, open_after: int = GRIPPER_OPEN_AFTER
) -> np.ndarray:
    """``(16,)`` float32 gripper commands of the 4-phase sequence: closed on waypoints
    ``close_after .. open_after - 1``, open elsewhere."""
    i = np.arange(HORIZON)
    closed = (i >= close_after) & (i < open_after)
    return np.where(closed, GRIPPER_CLOSE, GRIPPER_OPEN).astype(np.float32)


def with_schedule(hand: np.ndarray) -> np.ndarray:
    """``(16, 3)`` hand targets -> ``(16, 4)`` actions with the 4-phase gripper commands (for
    policies whose output is the hand alone)."""
    hand = np.asarray(hand)
    if hand.shape != (HORIZON, HAND_DIM):
        raise ValueError(f"hand targets must have shape ({HORIZON}, {HAND_DIM}), got {hand.shape}")
    return np.concatenate([hand, schedule_commands()[:, None].astype(hand.dtype)], axis=1)
