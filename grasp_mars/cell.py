"""The grasping cell: scene + camera + arm + executor + grasp outcome, one round at a time.

A round: reset the world, build the scene (pile or packed), then up to ``interactions``
interactions. Each interaction moves the arm to the observe pose (that time counts in the
round's clock), renders one side-view depth image with the arm hidden, hands an
:class:`Observation` to the policy, executes the returned ``(16, 3)`` sequence and judges it:

* an **attempt** is an executed sequence whose gripper closed;
* a **success** when, at the end of the carry (waypoint ``check_after``), some object was
  lifted at least ``LIFT_SUCCESS_M`` above where it was when the gripper closed and still
  touches a finger;
* an object is **removed** when it ends inside the target box; objects that leave the
  workspace otherwise are removed and counted as **lost**.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_mars.constants import (
    ENV_STATE_PER_OBJECT,
    INTERACTIONS_PER_ROUND,
    LIFT_SUCCESS_M,
    OBJECTS_PER_ROUND,
)
from grasp_mars.control.executor import ExecutionRecord, Executor, ExecutorConfig
from grasp_mars.control.kinematics import ArmKinematics
from grasp_mars.geometry import CameraConfig
from grasp_mars.sim.camera import Camera
from grasp_mars.sim.robot import OBSERVE_Q_RAD, Robot
from grasp_mars.sim.scene import Scene, SceneConfig, build_scene, load_object_set
from grasp_mars.sim.world import World
from grasp_mars.timing import Timers


@dataclass
class CellConfig:
    """The cell: scene, camera and executor settings."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    interactions: int = INTERACTIONS_PER_ROUND
    """Interactions (observations) per round."""
    release_settle_s: float = 0.5
    """Sim seconds to let a released object fall before it is counted."""


@dataclass
class ObjectState:
    """Privileged truth about one object (for the oracle, analysis and datasets only)."""

    name: str
    position_world_m: np.ndarray
    quaternion_xyzw: np.ndarray
    vertices_world_m: np.ndarray


@dataclass
class Observation:
    """What reaches the policy at an interaction (``objects`` is privileged)."""

    depth_m: np.ndarray  # (H, W) float32
    intrinsics: np.ndarray  # (3, 3)
    T_world_cam: np.ndarray  # (4, 4)
    tcp_world_m: np.ndarray  # (3,)
    q_rad: np.ndarray  # (6,)
    gripper_closure: float
    sim_time_s: float
    interaction: int
    objects: list[ObjectState]


@dataclass
class InteractionResult:
    record: ExecutionRecord
    attempted: bool
    success: bool
    grasped: str | None
    removed: list[str]
    lost: list[str]
    observe_s: float
    objects_left: int


class GraspCell:
    """Owns one PyBullet world; reusable across rounds."""

    def __init__(self, config: CellConfig | None = None, timers: Timers | None = None):
        self.config = config or CellConfig()
        self.config.scene.validate()
        self.config.executor.validate()
        self.timers = timers or Timers()
        self.object_set = load_object_set(self.config.scene.objects, self.config.scene.object_scale)
        self.world = World(timers=self.timers)
        self.kinematics = ArmKinematics()
        self.scene: Scene | None = None
        self.robot: Robot | None = None
        self.camera: Camera | None = None
        self.executor: Executor | None = None
        self.round_start_s = 0.0
        self.objects_at_start = 0
        self.interaction = 0

    def reset(self, rng: np.random.Generator) -> None:
        """Start a round: a fresh world, the arm at the observe pose, a new scene."""
        self.world.reset()
        self.robot = Robot(self.world, OBSERVE_Q_RAD)
        self.camera = Camera(self.world, self.config.camera)
        self.scene = build_scene(self.world, self.config.scene, self.object_set, rng)
        self.executor = Executor(self.robot, self.config.executor, self.kinematics, self.timers)
        self.round_start_s = self.world.sim_time_s
        self.objects_at_start = len(self.scene.objects)
        self._slots = sorted(self.scene.objects)
        self.interaction = 0

    @property
    def round_time_s(self) -> float:
        return self.world.sim_time_s - self.round_start_s

    @property
    def done(self) -> bool:
        return self.interaction >= self.config.interactions or not self.scene.objects

    def objects_state(self) -> list[ObjectState]:
        out = []
        for body, obj in sorted(self.scene.objects.items()):
            pos, _ = self.scene.pose(body)
            quat = np.asarray(self.world.p.getBasePositionAndOrientation(body)[1])
            out.append(ObjectState(obj.spec.name, pos, quat, self.scene.vertices_world(body)))
        return out

    def environment_state(self) -> np.ndarray:
        """Privileged object poses as a fixed-size vector ``(OBJECTS_PER_ROUND * 8,)``: per
        object slot ``[x, y, z, qx, qy, qz, qw, present]`` (world frame, metres), slots in the
        order objects were loaded; a removed object's slot is zero with ``present = 0``."""
        out = np.zeros((OBJECTS_PER_ROUND, ENV_STATE_PER_OBJECT), dtype=np.float32)
        for slot, body in enumerate(self._slots[:OBJECTS_PER_ROUND]):
            if body in self.scene.objects:
                pos, quat = self.world.p.getBasePositionAndOrientation(body)
                out[slot] = [*pos, *quat, 1.0]
        return out.reshape(-1)

    def render(self) -> np.ndarray:
        """Depth image with the arm hidden (wherever the arm is)."""
        self.robot.set_visible(False)
        depth = self.camera.render_depth()
        self.robot.set_visible(True)
        return depth

    def observe(self, move: bool = True) -> tuple[Observation, float]:
        """Move to the observe pose (unless ``move`` is False: an observation that arrives
        wherever the arm is, as with random intervals), render, and return the observation and
        the move's sim seconds."""
        observe_s = 0.0
        if move:
            observe_s = self.executor.move_joints(OBSERVE_Q_RAD)
            self.executor.take_path()  # the observe move is not part of any sequence's path
        obs = Observation(
            depth_m=self.render(),
            intrinsics=self.camera.intrinsics,
            T_world_cam=self.camera.T_world_cam,
            tcp_world_m=self.robot.tcp_position_world(),
            q_rad=self.robot.arm_q_rad(),
            gripper_closure=self.robot.gripper_closure(),
            sim_time_s=self.world.sim_time_s,
            interaction=self.interaction,
            objects=self.objects_state(),
        )
        return obs, observe_s

    def execute(
        self,
        targets_norm: np.ndarray,
        mask: np.ndarray | None = None,
        observe_s: float = 0.0,
        on_waypoint=None,
        interrupted: bool = False,
    ) -> InteractionResult:
        """Execute one sequence and judge it. ``on_waypoint(i, success_so_far)`` is called after
        the cell has judged waypoint ``i``.

        ``interrupted``: the masked-out rest of the sequence is cut off by the next observation
        (random intervals), so the arm does not hold for it, the gripper keeps its state and no
        release settle is added; otherwise a sequence that ends closed lets go, and the cell
        waits ``release_settle_s`` before counting what reached the box."""
        sched = self.config.executor.gripper
        z_at_close: dict[int, float] = {}
        held: dict[str, object] = {"name": None, "closed": False}

        def judge(i: int) -> None:
            if i == sched.close_after:
                held["closed"] = True
                for body in self.scene.objects:
                    z_at_close[body] = float(self.scene.pose(body)[0][2])
            elif i == sched.check_after and held["closed"]:
                for body in self.scene.objects:
                    lifted = self.scene.pose(body)[0][2] - z_at_close.get(body, np.inf)
                    if lifted >= LIFT_SUCCESS_M and self.robot.finger_contacts(body) > 0:
                        held["name"] = self.scene.objects[body].spec.name
                        break
            if on_waypoint is not None:
                on_waypoint(i, held["name"] is not None)

        record = self.executor.execute(
            targets_norm, mask, on_waypoint=judge, hold_masked=not interrupted
        )
        if not interrupted:
            if record.gripper_closed[-1]:  # a sequence that never opened: let go
                self.robot.command_gripper(False)
            self.world.step(int(self.config.release_settle_s / self.world.dt_s))
        removed, lost = self.scene.remove_outside()
        self.interaction += 1
        return InteractionResult(
            record=record,
            attempted=bool(held["closed"]),
            success=held["name"] is not None,
            grasped=held["name"],
            removed=removed,
            lost=lost,
            observe_s=observe_s,
            objects_left=len(self.scene.objects),
        )

    def close(self) -> None:
        self.world.close()
