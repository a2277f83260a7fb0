"""The one mapping between the policies' normalised actions and metres.

A normalised hand target ``a in [-1, 1]^3`` maps affinely onto the action volume
``[ACTION_LOW_WS_M, ACTION_HIGH_WS_M]`` in the workspace frame; adding the workspace origin
gives the world frame. The action volume is the 30 cm workspace cube plus, along -y, the strip
over the target box, so that the carry and place phases of a sequence can reach the box.
"""

from __future__ import annotations

import numpy as np

from grasp_mars.constants import ACTION_HIGH_WS_M, ACTION_LOW_WS_M, WORKSPACE_ORIGIN_WORLD_M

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
