"""Named constants of the grasping cell: dimensions, frames and units. Imports nothing.

Frames
------
* **world**: PyBullet's frame; the arm's base sits at the origin, +z up.
* **workspace**: a 30 x 30 x 30 cm cube in front of the arm, as in GIGA/VGN. Its origin is
  the cube's corner ``WORKSPACE_ORIGIN_WORLD_M``; so ``p_world = p_workspace + origin``.
* **normalised action space**: policies speak in ``[-1, 1]`` per channel. One function,
  :func:`grasp_mars.control.action_space.normalised_to_workspace`, maps the hand target to metres
  in the workspace frame, another (``normalised_to_yaw``) the yaw channel to radians. The
  action volume is the workspace cube extended along -y over the target box (the place phase
  of a grasp has to reach the box), see ``ACTION_LOW_WS_M``.
"""

from __future__ import annotations

# ---- sequences -------------------------------------------------------------------------
HORIZON = 16
"""Waypoints per action sequence (the paper's a_{t:t+15})."""
HAND_DIM = 3
"""Cartesian hand target (x, y, z): the first columns of an action."""
YAW_INDEX = 3
"""The action's column of the hand's yaw about world z (the hand stays top-down)."""
ACTION_DIM = 5
"""One waypoint's action: the hand target (x, y, z), its yaw and the gripper command, as
LeRobot's arm datasets end their actions with the gripper. Normalised, like the hand target:
yaw in [-1, 1] spans the half turn [-pi/2, pi/2] (a parallel jaw's yaw and yaw + pi are one
grasp); gripper > 0 closes it, <= 0 opens it (``GRIPPER_CLOSE`` / ``GRIPPER_OPEN`` are the
values written). The gripper is always the last column."""
FIXED_WRIST_ACTION_DIM = 4
"""A fixed-wrist waypoint (the paper's hand): x, y, z and the gripper, no yaw column. Models
trained before the wrist turned, and the paper's configuration, speak it."""
GRIPPER_CLOSE = 1.0
GRIPPER_OPEN = -1.0
INTERACTIONS_PER_ROUND = 6
OBJECTS_PER_ROUND = 6
ROBOT_STATE_DIM = 5
"""The robot's own state (``observation.state``): hand x, y, z, its yaw and the gripper's
width."""
FIXED_WRIST_STATE_INDEX = (0, 1, 2, 4)
"""The columns of ``observation.state`` a fixed-wrist model reads (no yaw)."""
OBJECT_POSE_SIZE = 8
"""Per object in ``privileged.objects``: x, y, z, qx, qy, qz, qw, present."""

# ---- physics ---------------------------------------------------------------------------
PHYSICS_HZ = 240
"""Physics steps per sim second (``--scene.physics_hz``), GIGA's benchmark rate. 120 runs an
evaluation in 0.4-0.75 of the wall time, but it is another benchmark: on the same 7 scene sets
(seed 0, 15 rounds) the heightmap rule grasped 0.045 less on average there (0.000 to -0.120),
while the oracle grasped +0.010 and MARS-TD3-BC +0.009 (docs/cell-and-executor.md)."""
PHYSICS_HZ_RANGE = (60, 1000)
"""The physics rates the cell accepts."""
SIM_DT_S = 1.0 / PHYSICS_HZ
SOLVER_ITERATIONS = 150

# ---- workspace (world frame, metres) ---------------------------------------------------
WORKSPACE_SIZE_M = 0.30
"""Edge length l of the workspace cube."""
WORKSPACE_ORIGIN_WORLD_M = (0.30, -0.15, 0.0)
"""World position of the workspace corner: x 0.30-0.60, y -0.15-0.15, z 0-0.30. A prototype
found that a top-down hand reaches every point of this cube with no IK failure, while a cube
centred at x 0.50 (or 0.25-0.30) fails in corners."""
WORKSPACE_CENTER_WORLD_M = (0.45, 0.0, 0.15)

# The action volume (workspace frame): the cube, plus the strip over the box at -y.
ACTION_LOW_WS_M = (0.0, -0.30, 0.0)
ACTION_HIGH_WS_M = (0.30, 0.30, 0.30)

# ---- target box (world frame) ----------------------------------------------------------
BOX_CENTER_WORLD_M = (0.45, -0.36, 0.0)
BOX_GLOBAL_SCALING = 0.5
"""``tray/traybox.urdf`` at scale 0.5 is about 0.30 x 0.30 m inside."""
BOX_INNER_HALF_EXTENT_M = 0.14
RELEASE_POINT_WORLD_M = (0.45, -0.33, 0.20)
"""Where the hand opens over the box (TCP height 0.20 m)."""

# ---- table ------------------------------------------------------------------------------
TABLE_TOP_Z_M = 0.0

# ---- gripper ------------------------------------------------------------------------------
TCP_OFFSET_M = 0.172
"""Tool centre point, along link6's +z (between the finger pads)."""
GRIPPER_OPEN_RAD = 0.0
GRIPPER_CLOSED_RAD = 0.85
GRIPPER_MAX_OPENING_M = 0.089
"""Pad gap when fully open."""
FINGER_LATERAL_FRICTION = 2.0
"""Default PyBullet friction (0.5) grasped ~45 % in a prototype; 2.0 mattered most."""

# ---- the 4-phase sequence's gripper commands (control.gripper.schedule_commands) ------------
GRIPPER_CLOSE_AFTER = 7
"""The 4-phase sequence commands the gripper closed from waypoint 7 (its grasp waypoint)."""
GRIPPER_OPEN_AFTER = 15
"""... and open again from waypoint 15 (over the box)."""

# ---- grasp outcome ------------------------------------------------------------------------
LIFT_SUCCESS_M = 0.05
"""A grasp succeeds when, before the gripper opens again, the object it closed on rose at least
this much above where it was at the close and still touches a finger."""

# ---- camera -------------------------------------------------------------------------------
CAMERA_RADIUS_M = 2 * WORKSPACE_SIZE_M  # r = 2l
CAMERA_POLAR_RAD = 1.0471975511965976  # theta = pi/3 from vertical
CAMERA_FOV_DEG = 45.0
CAMERA_NEAR_M = 0.1
CAMERA_FAR_M = 2.0
DEPTH_RESOLUTION = 64
"""Default depth image side (H = W). At 64 x 64 a pixel spans ~7.8 mm at the workspace centre,
so 2-7 cm objects are 3-9 pixels across. Rendering is not what limits us (with the arm hidden:
~1.1 ms at 64, ~2.9 ms at 128, `make bench`); dataset size and encoder cost are: depth is stored
at every frame (16 KB per 64 x 64 float32 frame, ~1.5 MB per round; 4x that at 128) and the CNN
runs on 2 CPU cores."""
