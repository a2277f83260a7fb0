"""Batched kinematics of the xArm6 with pytorch-kinematics: FK of the tool centre point and a
damped-least-squares IK for a top-down hand at any yaw. No PyBullet here.

The chain is built from ``sim_assets/xarm6_kinematics.urdf`` (pybullet_data's xArm6 with the
``<transmission>`` elements stripped) up to ``link6``; the TCP sits ``TCP_OFFSET_M`` along
link6's +z. A top-down hand at yaw 0 is link6 rotated by ``R_WORLD_LINK6_TOPDOWN =
diag(1, -1, -1)``: the fingers then close along world y. At yaw ``psi`` it is
``Rz(psi) @ R_WORLD_LINK6_TOPDOWN`` (:func:`topdown_rotation`): the fingers close along world y
turned by ``psi`` about z.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytorch_kinematics as pk
import torch

from grasp_mars.constants import TCP_OFFSET_M
from grasp_mars.geometry import hand_yaw

ASSETS_DIR = Path(__file__).resolve().parents[2] / "sim_assets"
KINEMATICS_URDF = ASSETS_DIR / "xarm6_kinematics.urdf"
EE_LINK = "link6"
ARM_DOF = 6
R_WORLD_LINK6_TOPDOWN = np.diag([1.0, -1.0, -1.0])


def topdown_rotation(yaw_rad: np.ndarray | float) -> np.ndarray:
    """``(B, 3, 3)`` link6 rotations of a top-down hand turned by ``yaw_rad (B,)`` about world z
    (``(3, 3)`` for a scalar)."""
    yaw = np.asarray(yaw_rad, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.zeros(yaw.shape + (3, 3))
    rz[..., 0, 0], rz[..., 0, 1], rz[..., 1, 0], rz[..., 1, 1] = c, -s, s, c
    rz[..., 2, 2] = 1.0
    return rz @ R_WORLD_LINK6_TOPDOWN


@dataclass
class IKResult:
    """Joint solutions ``q_rad (B, 6)``, TCP position residual ``pos_err_m (B,)``, orientation
    residual ``rot_err_rad (B,)``, and how many iterations ran."""

    q_rad: np.ndarray
    pos_err_m: np.ndarray
    rot_err_rad: np.ndarray
    iterations: int

    @property
    def converged(self) -> np.ndarray:
        return (self.pos_err_m < 1e-3) & (self.rot_err_rad < 1e-2)


class ArmKinematics:
    """FK/IK of the arm's TCP, batched over targets (float64 on the CPU)."""

    def __init__(self, urdf_path: Path = KINEMATICS_URDF, tcp_offset_m: float = TCP_OFFSET_M):
        chain = pk.build_serial_chain_from_urdf(Path(urdf_path).read_text(), EE_LINK)
        self.chain = chain.to(dtype=torch.float64)
        self.joint_names = self.chain.get_joint_parameter_names()
        low, high = self.chain.get_joint_limits()
        self.q_low_rad = np.asarray(low, dtype=np.float64)
        self.q_high_rad = np.asarray(high, dtype=np.float64)
        self._tcp_local = torch.tensor([0.0, 0.0, tcp_offset_m], dtype=torch.float64)
        self._low_t = torch.as_tensor(self.q_low_rad)
        self._high_t = torch.as_tensor(self.q_high_rad)

    # -- forward kinematics -------------------------------------------------------------
    def _fk(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        m = self.chain.forward_kinematics(q).get_matrix()  # (B, 4, 4) T_world_link6
        rot = m[:, :3, :3]
        pos = m[:, :3, 3] + rot @ self._tcp_local
        return pos, rot

    def fk(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP position ``(B, 3)`` and link6 rotation ``(B, 3, 3)`` for joints ``(B, 6)``."""
        q = torch.as_tensor(np.atleast_2d(q_rad), dtype=torch.float64)
        with torch.no_grad():
            pos, rot = self._fk(q)
        return pos.numpy(), rot.numpy()

    # -- inverse kinematics -------------------------------------------------------------
    def ik(
        self,
        p_world_tcp_m: np.ndarray,
        q_init_rad: np.ndarray,
        r_world_link6: np.ndarray = R_WORLD_LINK6_TOPDOWN,
        max_iterations: int = 60,
        tol_pos_m: float = 5e-5,
        tol_rot_rad: float = 5e-4,
        damping: float = 1e-3,
    ) -> IKResult:
        """Solve for TCP positions ``(B, 3)`` with hand rotation ``r_world_link6`` (``(3, 3)`` for
        all targets or ``(B, 3, 3)``, see :func:`topdown_rotation`), warm-started from
        ``q_init_rad`` (``(6,)`` for all targets or ``(B, 6)``). Joint limits are enforced by
        clamping every step. Damped least squares on the 6-d pose error with the Jacobian of
        the TCP point (pytorch-kinematics' ``locations``)."""
        target = torch.as_tensor(np.atleast_2d(p_world_tcp_m), dtype=torch.float64)
        batch = target.shape[0]
        q = torch.as_tensor(np.broadcast_to(q_init_rad, (batch, ARM_DOF)).copy())
        q = torch.clamp(q, self._low_t, self._high_t)
        r_des = torch.as_tensor(np.asarray(r_world_link6), dtype=torch.float64).expand(batch, 3, 3)
        eye6 = torch.eye(6, dtype=torch.float64)
        it = 0
        with torch.no_grad():
            for it in range(1, max_iterations + 1):  # noqa: B007 (read after the loop)
                # one FK pass gives link6's Jacobian and pose; move the Jacobian's reference
                # point to the TCP ourselves: J_v,tcp = J_v + J_w x (R t) (cheaper than
                # pytorch-kinematics' ``locations``, which recomputes the transforms)
                jac, t_world_link6 = self.chain.jacobian(q, ret_eef_pose=True)
                rot = t_world_link6[:, :3, :3]
                offset = rot @ self._tcp_local  # (B, 3) link6 origin -> TCP, world frame
                jac = torch.cat(
                    [
                        jac[:, :3]
                        + torch.cross(jac[:, 3:], offset[:, :, None].expand_as(jac[:, 3:]), dim=1),
                        jac[:, 3:],
                    ],
                    dim=1,
                )
                e_pos = target - (t_world_link6[:, :3, 3] + offset)
                # rotation error as an axis-angle vector (small-angle form, exact at zero)
                r_err = r_des @ rot.transpose(1, 2)
                e_rot = 0.5 * torch.stack(
                    [
                        r_err[:, 2, 1] - r_err[:, 1, 2],
                        r_err[:, 0, 2] - r_err[:, 2, 0],
                        r_err[:, 1, 0] - r_err[:, 0, 1],
                    ],
                    dim=1,
                )
                if bool(
                    ((e_pos.norm(dim=1) < tol_pos_m) & (e_rot.norm(dim=1) < tol_rot_rad)).all()
                ):
                    break
                err = torch.cat([e_pos, e_rot], dim=1).unsqueeze(-1)
                jjt = jac @ jac.transpose(1, 2) + damping * eye6
                dq = (jac.transpose(1, 2) @ torch.linalg.solve(jjt, err)).squeeze(-1)
                q = torch.clamp(q + dq, self._low_t, self._high_t)
            pos, rot = self._fk(q)
            pos_err = (target - pos).norm(dim=1)
            r_err = r_des @ rot.transpose(1, 2)
            cos = ((r_err.diagonal(dim1=1, dim2=2).sum(-1) - 1.0) / 2.0).clamp(-1.0, 1.0)
            rot_err = torch.arccos(cos)
        return IKResult(q.numpy(), pos_err.numpy(), rot_err.numpy(), it)

    def ik_topdown(
        self,
        p_world_tcp_m: np.ndarray,
        yaw_rad: np.ndarray,
        q_init_rad: np.ndarray,
        yaw_init_rad: float | None = None,
        **kw,
    ) -> IKResult:
        """IK for top-down hands at TCP positions ``(B, 3)`` and yaws ``(B,)`` (wrist yaws, as
        :func:`~grasp_mars.control.action_space.unwrap_yaw` gives them). Each target's warm start
        is ``q_init_rad`` with the last joint turned by the target's yaw change: with the hand
        pointing down, joint 6 turns it about world z by minus its own angle, so the solve starts
        at the target's yaw and converges as fast as a translation. ``yaw_init_rad``: the hand's
        yaw at ``q_init_rad`` when the caller has it (else one FK finds it)."""
        yaw = np.asarray(yaw_rad, dtype=np.float64).reshape(-1)
        q0 = np.broadcast_to(np.asarray(q_init_rad, dtype=np.float64), (len(yaw), ARM_DOF)).copy()
        if yaw_init_rad is None:
            yaw_init_rad = float(hand_yaw(self.fk(q0[:1])[1][0]))
        turn = (yaw - yaw_init_rad + np.pi) % (2 * np.pi) - np.pi
        q0[:, ARM_DOF - 1] -= turn
        return self.ik(p_world_tcp_m, q0, r_world_link6=topdown_rotation(yaw), **kw)
