"""The LeRobot feature spec of grasp_mars datasets: keys, dtypes, shapes. One frame = one
executed waypoint; one episode = one round.

In LeRobot's convention ``observation.state`` is the robot's own state (here the hand position,
its yaw and the gripper's width) and ``observation.environment_state`` the state of the world
around it (here the depth image's 512-d embedding, added on a derived dataset by
``grasp-mars-encode``). The depth is recorded twice: exactly, in metres
(``observation.depth``, what every grasp_mars model reads), and as a camera image a LeRobot
viewer shows (``observation.images.depth``, 8-bit,
:func:`~grasp_mars.data.lerobot_format.depth_image`).
The privileged object poses, which no policy reads, are ``privileged.objects``: outside
``observation.*``, so no lerobot policy takes them as an input.

Only the camera image's key contains the word "image": lerobot 0.4.4's stats code expects image
shapes there.
"""

from __future__ import annotations

from grasp_mars.constants import ACTION_DIM, OBJECT_POSE_SIZE, OBJECTS_PER_ROUND, ROBOT_STATE_DIM

FORMAT = 2
"""The recorded dataset's format: part of a pipeline's dataset folder key, so a cached dataset of
an older format is recorded again (2: the depth camera image, the poses as privileged.*)."""
FPS = 4
"""Nominal frame rate: one frame per waypoint, and a waypoint lasts ~0.25 s of sim time on
average. The real time of each frame is ``observation.sim_time``."""
TASK = "grasp the objects on the table and place them in the box"
ROBOT_TYPE = "xarm6_gripper"

DEPTH = "observation.depth"
DEPTH_VIEW = "observation.images.depth"
"""The depth as an 8-bit camera image ``(H, W, 3)`` (0.4-1.4 m as 0..255), for viewers."""
SIM_TIME = "observation.sim_time"
FRESH = "observation.fresh"
EE_POS = "observation.ee_pos"
JOINT_POS = "observation.joint_pos"
GRIPPER = "observation.gripper"
STATE = "observation.state"
"""The robot's own state, ``(5,)``: hand x, y, z (world, m), its yaw (rad, canonical in
``[-pi/2, pi/2)``) and the gripper's width (m)."""
STATE_NAMES = ["x", "y", "z", "yaw", "gripper_width"]
OBJECTS = "privileged.objects"
"""Privileged object poses (analysis and the encoder's probe only)."""
LEGACY_OBJECTS = "observation.objects"
"""Where datasets of an older format kept them (refused in one line: record them again)."""
ENV_STATE = "observation.environment_state"
"""The depth image's embedding, added on a derived dataset by grasp-mars-encode."""
ACTION = "action"
ACTION_NAMES = ["x", "y", "z", "yaw", "gripper"]
"""One waypoint, normalised: the hand target, its yaw and the gripper command (> 0 closed)."""
REWARD = "next.reward"
DONE = "next.done"
SUCCESS = "next.success"
INTERACTION_INDEX = "interaction_index"
INTERVAL = "interval"
"""Waypoints the frame's sequence ran before the next observation came (16: the whole)."""
WAYPOINT_INDEX = "waypoint_index"
YAW_SOURCE = "yaw_source"
"""How the recording policy chose the frame's yaw, an index into ``YAW_SOURCES``."""
YAW_SOURCES = ("fixed", "axis", "axis_noise", "uniform", "hand", "policy")
"""fixed: yaw 0 (a fixed wrist, or a policy without a yaw of its own) | axis: the jaws across
the object's narrowest horizontal extent (the oracle's vertices, the heightmap rule's blob) |
axis_noise: that axis plus Gaussian noise (the random policy's depth picks) | uniform: drawn
uniformly over the half turn | hand: the yaw the hand already had (a carry or a wait) |
policy: a learned policy's own."""


def dataset_features(height: int, width: int) -> dict[str, dict]:
    """Feature spec for ``LeRobotDataset.create`` with depth images of ``height x width``."""

    def f(dtype, shape, names=None):
        return {"dtype": dtype, "shape": shape, "names": names}

    return {
        DEPTH: f("float32", (height, width), ["height", "width"]),
        DEPTH_VIEW: f("image", (height, width, 3), ["height", "width", "channels"]),
        SIM_TIME: f("float32", (1,), ["seconds"]),
        FRESH: f("bool", (1,), ["fresh"]),
        EE_POS: f("float32", (3,), ["x", "y", "z"]),
        JOINT_POS: f("float32", (6,), [f"joint{i}" for i in range(1, 7)]),
        GRIPPER: f("float32", (1,), ["closure"]),
        STATE: f("float32", (ROBOT_STATE_DIM,), STATE_NAMES),
        OBJECTS: f(
            "float32",
            (OBJECTS_PER_ROUND * OBJECT_POSE_SIZE,),
            [
                f"obj{k}_{c}"
                for k in range(OBJECTS_PER_ROUND)
                for c in ("x", "y", "z", "qx", "qy", "qz", "qw", "present")
            ],
        ),
        ACTION: f("float32", (ACTION_DIM,), ACTION_NAMES),
        REWARD: f("float32", (1,), None),
        DONE: f("bool", (1,), None),
        SUCCESS: f("bool", (1,), None),
        INTERACTION_INDEX: f("int64", (1,), None),
        INTERVAL: f("int64", (1,), None),
        WAYPOINT_INDEX: f("int64", (1,), None),
        YAW_SOURCE: f("int64", (1,), None),
    }
