"""The grasping cell: scene + camera + arm + executor + grasp outcome, one round at a time.

A round: reset the world, build the scene (pile or packed), then up to ``interactions``
interactions. Each interaction moves the arm to the observe pose (that time counts in the
round's clock) or observes wherever the arm is, renders one side-view depth image (the arm
hidden when it parks, else filtered out of the image: the self filter), hands an
:class:`Observation` to the policy, executes the returned ``(16, 5)`` sequence (hand targets,
yaws and gripper commands) and judges it. The grasp in progress belongs to
the cell, not to a sequence, so one sequence can close and the next one lift and place:

* an **attempt** is a close of the gripper;
* it is a **success** once, after that close and before the gripper opens again, some object
  has risen at least ``LIFT_SUCCESS_M`` above where it was at the close and still touches a
  finger (judged after every waypoint, whichever sequence does the lifting);
* an object is **removed** when it ends inside the target box; objects that leave the
  workspace otherwise are removed and counted as **lost**.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from grasp_mars.constants import (
    GRIPPER_MAX_OPENING_M,
    HORIZON,
    INTERACTIONS_PER_ROUND,
    LIFT_SUCCESS_M,
    OBJECT_POSE_SIZE,
    OBJECTS_PER_ROUND,
)
from grasp_mars.control.action_space import ActionConfig, canonical_yaw
from grasp_mars.control.executor import ExecutionRecord, Executor, ExecutorConfig
from grasp_mars.control.kinematics import ArmKinematics
from grasp_mars.geometry import CameraConfig, hand_yaw
from grasp_mars.sim.camera import Camera
from grasp_mars.sim.robot import OBSERVE_Q_RAD, Robot
from grasp_mars.sim.scene import Scene, SceneConfig, build_scene, load_object_set
from grasp_mars.sim.world import World
from grasp_mars.timing import Timers

IN_FLIGHT_SPEED_M_S = 0.05
"""An object faster than this (falling into the box, say) is not yet counted anywhere."""


@dataclass
class CellConfig:
    """The cell: scene, camera and executor settings."""

    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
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
    tcp_yaw_rad: float
    """The hand's yaw about world z (:func:`~grasp_mars.geometry.hand_yaw`)."""
    q_rad: np.ndarray  # (6,)
    gripper_closure: float
    gripper_closed: bool
    """The gripper's commanded state (closed since its last close command)."""
    sim_time_s: float
    interaction: int
    objects: list[ObjectState]
    wrist: bool = True
    """The hand can turn its wrist (``action.yaw``); a scripted policy plans yaw 0 without."""

    @property
    def state(self) -> np.ndarray:
        """The robot's own state ``(5,)`` float32 (``observation.state``): hand x, y, z, its yaw
        and the gripper's width."""
        return robot_state(self.tcp_world_m, self.tcp_yaw_rad, self.gripper_closure)


def gripper_width_m(closure: float) -> float:
    """The finger pads' gap from the gripper's closure (its drive angle as a fraction of
    closed): linear in the angle, ``GRIPPER_MAX_OPENING_M`` open and 0 closed on nothing."""
    return float(GRIPPER_MAX_OPENING_M * (1.0 - float(closure)))


def robot_state(tcp_world_m: np.ndarray, yaw_rad: float, closure: float) -> np.ndarray:
    """``(5,)`` float32: hand x, y, z (world, m), its yaw as a jaw yaw (canonical, in
    ``[-pi/2, pi/2)`` rad: yaw and yaw + pi are one grasp) and the gripper's width (m)."""
    return np.r_[
        np.asarray(tcp_world_m, dtype=np.float64), canonical_yaw(yaw_rad), gripper_width_m(closure)
    ].astype(np.float32)


@dataclass
class InteractionResult:
    record: ExecutionRecord
    attempted: bool
    """The gripper closed during this interaction."""
    success: bool
    """A grasp (this interaction's close or an earlier one) was judged successful in it."""
    grasped: str | None
    removed: list[str]
    lost: list[str]
    observe_s: float
    objects_left: int
    success_at: int | None = None
    """The waypoint after which the success was judged."""


@dataclass
class Grasp:
    """The grasp in progress, from a close of the gripper until it opens again."""

    z_at_close_m: dict[int, float]
    """Each object's height when the gripper closed."""
    held: str | None = None
    """The object judged lifted (a success), once it is."""


class GraspCell:
    """Owns one PyBullet world; reusable across rounds."""

    def __init__(self, config: CellConfig | None = None, timers: Timers | None = None):
        self.config = config or CellConfig()
        self.config.scene.validate()
        self.config.executor.validate()
        self.timers = timers or Timers()
        self.object_set = load_object_set(self.config.scene.objects, self.config.scene.object_scale)
        self.world = World(dt_s=1.0 / self.config.scene.physics_hz, timers=self.timers)
        self.kinematics = ArmKinematics()
        self.scene: Scene | None = None
        self.robot: Robot | None = None
        self.camera: Camera | None = None
        self.executor: Executor | None = None
        self.round_start_s = 0.0
        self.objects_at_start = 0
        self.interaction = 0
        self.grasp: Grasp | None = None
        self.parked = True
        """Observations are taken with the arm parked at the observe pose (the fixed protocol),
        so renders hide it; the round loop sets False for intermittent rounds."""

    def reset(self, rng: np.random.Generator) -> None:
        """Start a round: a fresh world, the arm at the observe pose, a new scene."""
        self.world.reset()
        self.robot = Robot(self.world, OBSERVE_Q_RAD)
        self.camera = Camera(self.world, self.config.camera)
        self.scene = build_scene(self.world, self.config.scene, self.object_set, rng)
        self.executor = Executor(
            self.robot, self.config.executor, self.kinematics, self.timers, self.config.action.yaw
        )
        self.round_start_s = self.world.sim_time_s
        self.objects_at_start = len(self.scene.objects)
        self._slots = sorted(self.scene.objects)
        self.interaction = 0
        self.grasp = None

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

    def object_poses(self) -> np.ndarray:
        """Privileged object poses as a fixed-size vector ``(OBJECTS_PER_ROUND * 8,)``: per
        object slot ``[x, y, z, qx, qy, qz, qw, present]`` (world frame, metres), slots in the
        order objects were loaded; a removed object's slot is zero with ``present = 0``."""
        out = np.zeros((OBJECTS_PER_ROUND, OBJECT_POSE_SIZE), dtype=np.float32)
        for slot, body in enumerate(self._slots[:OBJECTS_PER_ROUND]):
            if body in self.scene.objects:
                pos, quat = self.world.p.getBasePositionAndOrientation(body)
                out[slot] = [*pos, *quat, 1.0]
        return out.reshape(-1)

    def render(self) -> np.ndarray:
        """The depth image: with the arm hidden while the arm parks to observe (the fixed
        protocol), else with the arm in the scene and its own pixels filtered out (set to the
        far plane, unseen: the self filter)."""
        if self.parked:
            return self.camera.render_depth()
        with self.robot.in_view():  # the arm's low-polygon render proxies (grasp_mars.sim.robot)
            return self.camera.render_depth(filter_bodies=self.robot.proxy_bodies)

    def observe(self, move: bool = True) -> tuple[Observation, float]:
        """Move to the observe pose (unless ``move`` is False: an observation that arrives
        wherever the arm is, as with random intervals), render, and return the observation and
        the move's sim seconds."""
        observe_s = 0.0
        if move:
            observe_s = self.executor.move_joints(OBSERVE_Q_RAD)
            self.executor.take_path()  # the observe move is not part of any sequence's path
        tcp, r_world_link6 = self.robot.tcp_pose_world()
        obs = Observation(
            depth_m=self.render(),
            intrinsics=self.camera.intrinsics,
            T_world_cam=self.camera.T_world_cam,
            tcp_world_m=tcp,
            tcp_yaw_rad=float(hand_yaw(r_world_link6)),
            q_rad=self.robot.arm_q_rad(),
            gripper_closure=self.robot.gripper_closure(),
            gripper_closed=self.executor.closed,
            sim_time_s=self.world.sim_time_s,
            interaction=self.interaction,
            objects=self.objects_state(),
            wrist=self.config.action.yaw,
        )
        return obs, observe_s

    def robot_state(self) -> np.ndarray:
        """The robot's own state now (``observation.state``, :func:`robot_state`)."""
        tcp, r_world_link6 = self.robot.tcp_pose_world()
        return robot_state(tcp, float(hand_yaw(r_world_link6)), self.robot.gripper_closure())

    def execute(
        self,
        targets_norm: np.ndarray,
        mask: np.ndarray | None = None,
        observe_s: float = 0.0,
        on_waypoint=None,
        interrupted: bool = False,
        cut: int = HORIZON,
    ) -> InteractionResult:
        """Execute one sequence and judge it. ``on_waypoint(i, success_so_far)`` is called after
        the cell has judged waypoint ``i``; ``cut``: only waypoints before it run (the next
        observation arrives then).

        ``interrupted``: the next sequence takes over where this one ends (intermittent
        control), so the arm does not hold for masked waypoints, the gripper keeps its state and
        no release settle is added; otherwise a sequence that ends closed lets go, and the cell
        waits ``release_settle_s`` before counting what reached the box."""
        verdict = {"attempted": False, "success_at": None}

        def judge(i: int) -> None:
            self._judge(i, verdict)
            if on_waypoint is not None:
                on_waypoint(i, verdict["success_at"] is not None)

        record = self.executor.execute(
            targets_norm, mask, on_waypoint=judge, hold_masked=not interrupted, cut=cut
        )
        if not interrupted:
            self.let_go()
            removed, lost = self.scene.remove_outside()
        else:  # the next sequence takes over: what is held or still falling counts later
            removed, lost = self.scene.remove_outside(skip=self.in_flight())
        self.interaction += 1
        success = verdict["success_at"] is not None
        return InteractionResult(
            record=record,
            attempted=verdict["attempted"],
            success=success,
            grasped=verdict.get("held"),
            removed=removed,
            lost=lost,
            observe_s=observe_s,
            objects_left=len(self.scene.objects),
            success_at=verdict["success_at"],
        )

    def let_go(self) -> None:
        """Open the gripper if it is closed, and wait ``release_settle_s`` for what falls."""
        if self.executor.closed:  # a sequence that never opened
            self.executor.command_gripper(False)
            self.grasp = None
        self.world.step(int(self.config.release_settle_s / self.world.dt_s))

    def in_flight(self, speed_m_s: float = IN_FLIGHT_SPEED_M_S) -> set[int]:
        """Objects not yet anywhere: touching a finger, or moving faster than ``speed_m_s``."""
        out = set()
        for body in self.scene.objects:
            lin = np.linalg.norm(self.world.p.getBaseVelocity(body)[0])
            if lin > speed_m_s or self.robot.finger_contacts(body) > 0:
                out.add(body)
        return out

    def finish(self) -> tuple[list[str], list[str]]:
        """End an intermittent round: let go, let it settle, and count what reached the box
        and what was lost since the last interaction (``(in_box, lost)`` names)."""
        self.let_go()
        return self.scene.remove_outside()

    def _judge(self, i: int, verdict: dict) -> None:
        """After waypoint ``i``: a close starts a grasp (an attempt), an open ends it, and a
        grasp whose object has risen ``LIFT_SUCCESS_M`` while a finger touches it succeeds."""
        closed = self.executor.closed
        if closed and self.grasp is None:
            verdict["attempted"] = True
            z = {body: float(self.scene.pose(body)[0][2]) for body in self.scene.objects}
            self.grasp = Grasp(z_at_close_m=z)
        elif not closed:
            self.grasp = None
            return
        if self.grasp.held is not None:
            return
        for body in self.scene.objects:
            lifted = self.scene.pose(body)[0][2] - self.grasp.z_at_close_m.get(body, np.inf)
            if lifted >= LIFT_SUCCESS_M and self.robot.finger_contacts(body) > 0:
                self.grasp.held = verdict["held"] = self.scene.objects[body].spec.name
                verdict["success_at"] = i
                break

    def close(self) -> None:
        self.world.close()
