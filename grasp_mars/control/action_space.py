"""The one mapping between the policies' normalised actions and metres, radians and the
gripper command.

An action is ``(x, y, z, yaw, gripper)`` per waypoint (``ACTION_DIM``). A normalised hand target
``a in [-1, 1]^3`` maps affinely onto the action volume ``[ACTION_LOW_WS_M, ACTION_HIGH_WS_M]``
in the workspace frame; adding the workspace origin gives the world frame. The action volume is
the 30 cm workspace cube plus, along -y, the strip over the target box, so that the carry and
place phases of a sequence can reach the box.

The yaw turns the top-down hand about world z: ``yaw_rad = a * pi / 2``, so ``[-1, 1]`` spans
the half turn. A parallel jaw's yaw and yaw + pi are one grasp, so both ends of the channel are
the same grasp and no target needs a value outside it: the executor turns the wrist to the
equivalent of each waypoint's yaw (mod pi) nearest the one before (:func:`unwrap_yaw`), so a
sequence whose yaw crosses +-pi/2 turns the wrist a little, never by a half turn. Recorded yaws
are canonical, in ``[-pi/2, pi/2)``. A fixed-wrist action (the paper's hand,
``FIXED_WRIST_ACTION_DIM``) has no yaw column: :func:`full_action` gives it yaw 0, and
:class:`ActionConfig` ``yaw=false`` holds the wrist there whatever a policy says.

The gripper command is normalised too: > 0 closed, <= 0 open. The executor opens or closes the
gripper at the waypoints where the command changes (:mod:`grasp_mars.control.executor`);
:func:`schedule_commands` is the 4-phase sequence's command (closed from waypoint 7, the grasp,
open again from 15, over the box), the one the gripper followed by waypoint index before the
command was part of the action.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grasp_mars.constants import (
    ACTION_DIM,
    ACTION_HIGH_WS_M,
    ACTION_LOW_WS_M,
    FIXED_WRIST_ACTION_DIM,
    FIXED_WRIST_STATE_INDEX,
    GRIPPER_CLOSE,
    GRIPPER_CLOSE_AFTER,
    GRIPPER_OPEN,
    GRIPPER_OPEN_AFTER,
    HAND_DIM,
    HORIZON,
    ROBOT_STATE_DIM,
    WORKSPACE_ORIGIN_WORLD_M,
    YAW_INDEX,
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


YAW_HALF_RANGE_RAD = math.pi / 2
"""Yaw of a normalised yaw of 1 (the channel spans ``[-pi/2, pi/2]``)."""


@dataclass
class ActionConfig:
    """What the hand can do."""

    yaw: bool = True
    """The wrist turns: each waypoint's yaw turns the top-down jaws about world z. false: the
    paper's fixed wrist (the jaws close along world y; the yaw channel is held at 0, and the
    scripted policies plan for that)."""


def canonical_yaw(yaw_rad: np.ndarray | float) -> np.ndarray:
    """A jaw yaw modulo pi, in ``[-pi/2, pi/2)`` (yaw and yaw + pi are one grasp)."""
    return (np.asarray(yaw_rad, dtype=np.float64) + math.pi / 2) % math.pi - math.pi / 2


def normalised_to_yaw(a: np.ndarray | float) -> np.ndarray:
    """Normalised yaw(s) -> radians (``a * pi / 2``; no wrap here, see :func:`unwrap_yaw`)."""
    return np.asarray(a, dtype=np.float64) * YAW_HALF_RANGE_RAD


def yaw_to_normalised(yaw_rad: np.ndarray | float) -> np.ndarray:
    """Radians -> the canonical normalised yaw in ``[-1, 1)``."""
    return canonical_yaw(yaw_rad) / YAW_HALF_RANGE_RAD


def unwrap_yaw(yaw_rad: np.ndarray, yaw_now_rad: float, limit_rad: float = math.pi) -> np.ndarray:
    """``(N,)`` jaw yaws -> the wrist yaws that turn least: each the equivalent (mod pi) nearest
    the one before (the first nearest ``yaw_now_rad``), kept within ``+-limit_rad`` of the
    top-down hand (by a half turn back where the nearest would leave it)."""
    out = np.empty(len(yaw_rad))
    prev = float(yaw_now_rad)
    for i, y in enumerate(np.asarray(yaw_rad, dtype=np.float64)):
        y = prev + float(canonical_yaw(y - prev))
        if y > limit_rad:
            y -= math.pi
        elif y < -limit_rad:
            y += math.pi
        out[i] = prev = y
    return out


WAYPOINT_LAYOUTS = {
    HAND_DIM: [0, 1, 2],
    FIXED_WRIST_ACTION_DIM: [0, 1, 2, ACTION_DIM - 1],
    ACTION_DIM: list(range(ACTION_DIM)),
}
"""The action columns a waypoint of each width holds: the hand alone, a fixed wrist's (hand and
gripper), the whole action."""


def waypoint_columns(width: int) -> list[int]:
    """The action columns a waypoint of ``width`` values holds (:data:`WAYPOINT_LAYOUTS`);
    ValueError for another width."""
    if width not in WAYPOINT_LAYOUTS:
        raise ValueError(
            f"a waypoint has {HAND_DIM}, {FIXED_WRIST_ACTION_DIM} or {ACTION_DIM} values, "
            f"not {width}"
        )
    return WAYPOINT_LAYOUTS[width]


def full_action(seq: np.ndarray) -> np.ndarray:
    """A ``(..., 16, w)`` sequence in any waypoint layout -> ``(..., 16, 5)`` actions: ``w`` 3,
    the hand alone (yaw 0, the 4-phase gripper commands); 4, a fixed-wrist waypoint (x, y, z,
    gripper: yaw 0); 5, itself."""
    seq = np.asarray(seq)
    width = seq.shape[-1]
    waypoint_columns(width)  # a known layout
    if width == ACTION_DIM:
        return seq
    if width == HAND_DIM:
        seq = with_schedule(seq)
    return np.insert(seq, YAW_INDEX, 0.0, axis=-1)


def state_columns(yaw: bool) -> list[int]:
    """The columns of ``observation.state`` a model reads: all of them for a model whose
    waypoints carry the yaw, the fixed wrist's (x, y, z, gripper width) otherwise."""
    return list(range(ROBOT_STATE_DIM)) if yaw else list(FIXED_WRIST_STATE_INDEX)


def robot_state_of(state, yaw: bool):
    """The columns of ``observation.state`` rows ``(..., 5)`` (numpy or torch) that a model
    reads (:func:`state_columns`)."""
    if state.shape[-1] != ROBOT_STATE_DIM:
        raise ValueError(
            f"observation.state has {state.shape[-1]} values, expected {ROBOT_STATE_DIM} (hand x, "
            "y, z, yaw, gripper width)"
        )
    return state[..., state_columns(yaw)]


def gripper_closed(commands: np.ndarray) -> np.ndarray:
    """Bool array: where a gripper command (the action's last column) means closed."""
    return np.asarray(commands) > 0.0


def gripper_acts_ahead(commands: np.ndarray, closed_now: bool) -> bool:
    """Whether gripper ``commands`` (> 0 closed) close or open the gripper somewhere, starting
    from the commanded state ``closed_now``."""
    closed = np.asarray(commands) > 0
    prev = np.r_[closed_now, closed[:-1]]
    return bool(np.any(closed != prev))


def schedule_commands(
    close_after: int = GRIPPER_CLOSE_AFTER, open_after: int = GRIPPER_OPEN_AFTER
) -> np.ndarray:
    """``(16,)`` float32 gripper commands of the 4-phase sequence: closed on waypoints
    ``close_after .. open_after - 1``, open elsewhere."""
    i = np.arange(HORIZON)
    closed = (i >= close_after) & (i < open_after)
    return np.where(closed, GRIPPER_CLOSE, GRIPPER_OPEN).astype(np.float32)


def with_schedule(hand: np.ndarray, yaw: np.ndarray | float | None = None) -> np.ndarray:
    """``(16, 3)`` hand targets -> ``(16, 4)`` fixed-wrist actions with the 4-phase gripper
    commands (for policies whose output is the hand alone); with ``yaw`` (normalised, one value
    or ``(16,)``), ``(16, 5)`` actions with that yaw."""
    hand = np.asarray(hand)
    if hand.shape != (HORIZON, HAND_DIM):
        raise ValueError(f"hand targets must have shape ({HORIZON}, {HAND_DIM}), got {hand.shape}")
    cols = [hand]
    if yaw is not None:
        cols.append(np.broadcast_to(np.asarray(yaw, dtype=hand.dtype), (HORIZON,))[:, None])
    cols.append(schedule_commands()[:, None].astype(hand.dtype))
    return np.concatenate(cols, axis=1)
