"""The xArm6 with its gripper (pybullet_data ``xarm/xarm6_with_gripper.urdf``) on a fixed base.

Arm joints 1-6 under position control; the six gripper joints 8-13 (drive, knuckles, fingers)
all position-controlled to the same angle, 0 = open, 0.85 rad = closed (a prototype grasped
more in piles this way than with gear constraints). Finger pads get lateral friction 2.0.
Implements :class:`grasp_mars.control.executor.RobotInterface`.

The arm's own visual meshes (2,500-26,000 triangles a link) never render: they are transparent,
and a render that should see the arm (:meth:`Robot.in_view`) sees a low-polygon stand-in
instead, one collision-free body per link holding a convex hull of that link's visual mesh
(34-322 triangles; ``sim_assets/render_proxies/``, made by ``scripts/make_primitives.py``),
posed at the link. A 64x64 render with the arm in view and self-filtered costs 1.6-1.7 plain
renders instead of 15 (make bench), and the filtered image differs from the one of the real
meshes only along the arm's outline, in about 0.25 % of its pixels (tests/test_intermittent.py).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from grasp_mars.constants import (
    FINGER_LATERAL_FRICTION,
    GRIPPER_CLOSED_RAD,
    GRIPPER_OPEN_RAD,
    TCP_OFFSET_M,
)
from grasp_mars.sim.world import World

ARM_JOINTS = (1, 2, 3, 4, 5, 6)
GRIPPER_JOINTS = (8, 9, 10, 11, 12, 13)
FINGER_LINKS = (9, 12)
EE_LINK = 6
URDF = "xarm/xarm6_with_gripper.urdf"
OBSERVE_Q_RAD = np.array([-0.675, 0.367, -1.588, 0.0, 1.221, -0.675])
"""The observe pose: the hand over the target box (TCP at (0.45, -0.36, 0.20)). It hides none
of the workspace from the camera and keeps the drop zone clear, and it is where objects are
released, so the move there after a place is short."""

ARM_FORCE_N = (50.0, 50.0, 32.0, 32.0, 32.0, 20.0)
GRIPPER_FORCE_N = 50.0
GRIPPER_MAX_SPEED_RAD_S = 2.0
PROXY_DIR = Path(__file__).resolve().parents[2] / "sim_assets" / "render_proxies"
PROXY_PARK_WORLD_M = (0.0, 0.0, -5.0)
"""Where the render proxies wait between renders: below the table, out of the camera's view."""
PROXY_RGBA = (0.7, 0.7, 0.7, 1.0)
PROXY_HIDDEN_RGBA = (0.7, 0.7, 0.7, 0.0)
"""Between renders the proxies are also transparent, which TinyRenderer skips (out of view
alone, their triangles would still cost a render ~4 ms)."""


class Robot:
    """The arm in one :class:`World`."""

    def __init__(self, world: World, q_init_rad: np.ndarray = OBSERVE_Q_RAD):
        self.world = world
        p = world.p
        self.body = p.loadURDF(URDF, basePosition=(0, 0, 0), useFixedBase=True)
        for j in range(p.getNumJoints(self.body)):
            p.changeDynamics(self.body, j, linearDamping=0.0, angularDamping=0.0)
        for link in FINGER_LINKS:
            p.changeDynamics(self.body, link, lateralFriction=FINGER_LATERAL_FRICTION)
        self._visual_rgba = {
            link: tuple(vs[7]) for vs in p.getVisualShapeData(self.body) for link in [vs[1]]
        }
        self._proxies = self._load_proxies()
        self.proxy_bodies = tuple(body for _, body in self._proxies)
        """The render proxies' bodies (the self filter removes their pixels)."""
        self.set_visible(False)
        self._gripper_target = GRIPPER_OPEN_RAD
        self.reset(q_init_rad)

    @property
    def dt_s(self) -> float:
        return self.world.dt_s

    @property
    def sim_time_s(self) -> float:
        return self.world.sim_time_s

    def reset(self, q_rad: np.ndarray) -> None:
        """Teleport the arm (no time passes), gripper open."""
        p = self.world.p
        for j, q in zip(ARM_JOINTS, q_rad, strict=True):
            p.resetJointState(self.body, j, float(q))
        for j in GRIPPER_JOINTS:
            p.resetJointState(self.body, j, GRIPPER_OPEN_RAD)
        self.command_arm(np.asarray(q_rad), np.zeros(len(ARM_JOINTS)))
        self.command_gripper(False)

    def step(self, n: int = 1) -> None:
        self.world.step(n)

    def arm_q_rad(self) -> np.ndarray:
        states = self.world.p.getJointStates(self.body, ARM_JOINTS)
        return np.array([s[0] for s in states])

    def tcp_pose_world(self) -> tuple[np.ndarray, np.ndarray]:
        """TCP position ``(3,)`` and link6 rotation ``(3, 3)`` in the world frame."""
        ls = self.world.p.getLinkState(self.body, EE_LINK, computeForwardKinematics=True)
        r_world_link6 = np.array(self.world.p.getMatrixFromQuaternion(ls[5])).reshape(3, 3)
        return np.asarray(ls[4]) + r_world_link6 @ np.array([0, 0, TCP_OFFSET_M]), r_world_link6

    def tcp_position_world(self) -> np.ndarray:
        return self.tcp_pose_world()[0]

    def command_arm(self, q_rad: np.ndarray, qd_rad_s: np.ndarray) -> None:
        self.world.p.setJointMotorControlArray(
            self.body,
            ARM_JOINTS,
            self.world.p.POSITION_CONTROL,
            targetPositions=[float(x) for x in q_rad],
            targetVelocities=[float(x) for x in qd_rad_s],
            forces=ARM_FORCE_N,
        )

    def command_gripper(self, closed: bool) -> None:
        self._gripper_target = GRIPPER_CLOSED_RAD if closed else GRIPPER_OPEN_RAD
        p = self.world.p
        for j in GRIPPER_JOINTS:
            p.setJointMotorControl2(
                self.body,
                j,
                p.POSITION_CONTROL,
                targetPosition=self._gripper_target,
                force=GRIPPER_FORCE_N,
                maxVelocity=GRIPPER_MAX_SPEED_RAD_S,
            )

    def gripper_closure(self) -> float:
        """Drive joint angle as a fraction of fully closed, in [0, 1]."""
        q = self.world.p.getJointState(self.body, GRIPPER_JOINTS[0])[0]
        return float(np.clip(q / GRIPPER_CLOSED_RAD, 0.0, 1.0))

    def finger_contacts(self, body: int) -> int:
        """How many fingers (0, 1 or 2) touch ``body``."""
        p = self.world.p
        return sum(
            1 for link in FINGER_LINKS if p.getContactPoints(self.body, body, linkIndexA=link)
        )

    def _load_proxies(self) -> list[tuple[int, int]]:
        """``(link, proxy body)`` for every link with a visual mesh, parked out of view."""
        p = self.world.p
        out = []
        for vs in p.getVisualShapeData(self.body):
            link, scale, mesh, pos, orn = vs[1], vs[3], vs[4].decode(), vs[5], vs[6]
            obj = PROXY_DIR / f"{Path(mesh).stem}.obj"
            if not obj.is_file():
                raise FileNotFoundError(f"{obj} is missing; run make assets to rebuild it")
            shape = p.createVisualShape(
                p.GEOM_MESH,
                fileName=str(obj),
                meshScale=scale,
                visualFramePosition=pos,
                visualFrameOrientation=orn,
            )
            body = p.createMultiBody(0, -1, shape, basePosition=PROXY_PARK_WORLD_M)
            p.changeVisualShape(body, -1, rgbaColor=PROXY_HIDDEN_RGBA)
            out.append((link, body))
        return out

    @contextmanager
    def in_view(self) -> Iterator[None]:
        """The arm's render proxies at the arm's links while the block runs (a render inside it
        sees the arm), parked out of view after."""
        p = self.world.p
        links = [link for link, _ in self._proxies]
        states = p.getLinkStates(self.body, links, computeForwardKinematics=True)
        for (_, body), state in zip(self._proxies, states, strict=True):
            p.resetBasePositionAndOrientation(body, state[4], state[5])
            p.changeVisualShape(body, -1, rgbaColor=PROXY_RGBA)
        try:
            yield
        finally:
            for _, body in self._proxies:  # transparent: TinyRenderer skips them
                p.changeVisualShape(body, -1, rgbaColor=PROXY_HIDDEN_RGBA)
                p.resetBasePositionAndOrientation(body, PROXY_PARK_WORLD_M, (0, 0, 0, 1))

    def set_visible(self, visible: bool) -> None:
        """Show or hide the arm's own visual meshes (hidden from the start: renders see the
        proxies of :meth:`in_view`; shown, a render costs ~15x a plain one)."""
        p = self.world.p
        for link, rgba in self._visual_rgba.items():
            color = rgba if visible else (rgba[0], rgba[1], rgba[2], 0.0)
            p.changeVisualShape(self.body, link, rgbaColor=color)
