"""Trained policies in the round loop: a TD3-BC family model -> ``select_sequence(obs)``.

The folder is self-contained (see :mod:`grasp_mars.policies.td3bc.modeling_td3bc`): the policy
encodes the rendered depth with its own encoder (and reads the robot's own state, the hand
position, its yaw and the gripper's width, if it was trained to), decides, and returns the
``(16, 5)`` sequence: a model whose output is the hand alone (``(16, 3)``) follows the 4-phase
sequence's gripper commands, and a fixed-wrist model (``(16, 4)``, no yaw) acts at yaw 0
(:func:`grasp_mars.control.action_space.full_action`).
Dense-observation policies also say how often they observe (``observe_every`` waypoints).
Build one from a folder with :func:`grasp_mars.policies.factory.make_policy`.

How a decided sequence meets the next observation (``execution``):

* ``replace``, the paper's rule: every observation decides a new sequence, which replaces what
  is left of the old one;
* ``follow``: every decided sequence runs to its end across observations, as the scripted
  policies' plans do (:class:`~grasp_mars.policies.scripted.PlanFollower`). When what is left is
  shorter than a sequence, the next one is decided on the new observation, from where the queue
  ends (the robot's state there: the last queued hand target, the gripper open if its last
  command is), and appended. While what is left still closes or opens the gripper, no next one
  is decided: its image would show the object about to be grasped still on the table, or the one
  in hand over it (measured under U{1..16}, training seeds 0-2: GSR 0.906 deciding once the
  object is released, 0.788 deciding while it was still to be grasped or carried). The window is
  then padded by holding the last target. Nor is one decided while the heightmap of the new
  observation shows nothing to pick (no blob of at least 3 cells 1 cm above the table, what the
  closed gripper holds aside): the arm waits where the queue ends, as the oracle does, instead
  of closing on the empty table while the last object falls into the box. Under the fixed
  protocol every sequence runs whole, so both are the same.
"""

from __future__ import annotations

import numpy as np
import torch

from grasp_mars.constants import (
    GRIPPER_MAX_OPENING_M,
    HAND_DIM,
    HORIZON,
    WORKSPACE_ORIGIN_WORLD_M,
    YAW_INDEX,
)
from grasp_mars.control.action_space import (
    GRIPPER_OPEN,
    canonical_yaw,
    full_action,
    gripper_acts_ahead,
    normalised_to_world,
    normalised_to_yaw,
    world_to_normalised,
    yaw_to_normalised,
)
from grasp_mars.data import features as F
from grasp_mars.policies.td3bc.configuration_td3bc import EXECUTIONS
from grasp_mars.rollout.context import GraspMemory, read_context
from grasp_mars.rollout.plan_queue import PlanQueue

IN_HAND_XY_M = 0.06
"""With the gripper closed, a blob whose centre is this close (xy) to the hand is in it."""


def something_to_pick(heights: np.ndarray, cell_m: float, hand_xy=None) -> bool:
    """Whether a heightmap ``(cells, cells)`` (m above the table) shows an object: a blob
    (:func:`~grasp_mars.perception.heightmap.blob_cells`) not centred within ``IN_HAND_XY_M``
    of ``hand_xy`` (what a closed gripper holds; None: an open gripper)."""
    from grasp_mars.perception.heightmap import blob_cells

    origin = np.asarray(WORKSPACE_ORIGIN_WORLD_M[:2])
    for ii, jj in blob_cells(heights):
        if hand_xy is None:
            return True
        centre = origin + (np.r_[ii.mean(), jj.mean()] + 0.5) * cell_m  # row x, column y
        if np.linalg.norm(centre - np.asarray(hand_xy)[:2]) >= IN_HAND_XY_M:
            return True
    return False


class LearnedPolicy:
    """The round loop's interface around a trained TD3-BC policy."""

    def __init__(self, model, execution: str | None = None, **acting):
        """``model``: a trained TD3-BC family policy (loaded from its folder, or in memory while
        training); ``execution``: replace | follow (module docstring; None: the model config's
        own, replace for a folder trained before it had one); ``acting``: settings of a
        mars_td3bc policy that override its own (``candidates``, ``refine_iters``,
        ``flip_average``; validated by its config)."""
        if model.name == "mars":
            raise ValueError(
                f"{model.config.pretrained_path or 'this model'} is a MARS action decoder, not a "
                "policy; train --policy.type=mars_td3bc on it and evaluate that"
            )
        execution = execution or getattr(model.config, "execution", "replace")
        if execution not in EXECUTIONS:
            raise ValueError(f"policy.execution must be one of {EXECUTIONS}, got {execution!r}")
        if acting:
            model.set_acting(**acting)
        self.model = model.eval()
        self.name = model.config.type
        self.execution = execution
        self.observe_every: int | None = model.config.dense_every_waypoints
        self._heightmap = None
        self._memory = GraspMemory() if model.config.selection.failure_memory else None
        self._queue = PlanQueue()
        self._clear()

    def _clear(self) -> None:
        self._queue.clear()
        if self._memory is not None:
            self._memory.clear()
            self.model.remember_failed(None)

    def use_camera(self, camera) -> None:
        """Refuse a camera other than the one the policy's training images came from (its
        encoder records it): the heightmap and the image features would both be wrong."""
        from grasp_mars.geometry import check_camera

        check_camera(camera, self.model.encoder.camera)

    def reset(self, rng: np.random.Generator) -> None:
        # deterministic, except candidate latents: drawn from the round's generator
        self.start_round(int(rng.integers(2**31)) if self.model.config.selection.draws else None)

    def start_round(self, seed: int | None) -> None:
        """A new round: the queue and the memory emptied, the candidates' draws seeded with
        ``seed`` (None: left as they are, for a policy that draws none)."""
        if seed is not None:
            self.model.reseed_candidates(seed)
        self._clear()

    def decide(self, depth_m: np.ndarray, robot_state: np.ndarray | None) -> np.ndarray:
        """The ``(16, 5)`` float32 sequence the model decides for one depth image and the
        robot's state ``(5,)`` (read by a model trained with ``robot_state``)."""
        depth = torch.as_tensor(np.asarray(depth_m, dtype=np.float32))[None]
        expected = (self.model.encoder.config.height, self.model.encoder.config.width)
        if tuple(depth.shape[1:]) != expected:
            raise ValueError(
                f"the policy's encoder expects {expected} depth images, the camera gives "
                f"{tuple(depth.shape[1:])}"
            )
        batch = {F.DEPTH: depth}
        if self.model.config.robot_state:
            if robot_state is None:
                raise ValueError("this policy reads the robot's state; the observation has none")
            batch[F.STATE] = torch.as_tensor(np.asarray(robot_state, dtype=np.float32))[None]
        seq = self.model.predict_action_chunk(batch)[0].cpu().numpy()
        return full_action(seq.astype(np.float32))

    def select_sequence(self, obs) -> np.ndarray:
        if self.execution == "replace":
            return self.decide(obs.depth_m, getattr(obs, "state", None))
        queue = self._queue
        rest = queue.rest
        due = len(rest) < HORIZON and not gripper_acts_ahead(rest[:, -1], obs.gripper_closed)
        end = self._end_state(rest, obs)
        if due and self._something_to_pick(obs):
            plan = self.decide(obs.depth_m, end)
            queue.drop_done()
            queue.push(plan)
        if len(queue.rest):  # held at the queue's last waypoint where it is short
            return queue.window()
        # nothing queued (nothing to pick): hold where the hand is, open
        yaw = yaw_to_normalised(end[YAW_INDEX])
        hold = np.r_[world_to_normalised(end[:HAND_DIM]), yaw, GRIPPER_OPEN].astype(np.float32)
        return queue.window(hold)

    def _something_to_pick(self, obs) -> bool:
        if self._heightmap is None:
            from grasp_mars.perception.heightmap import Heightmap

            self._heightmap = Heightmap(self.model.encoder.camera)
        h = self._heightmap(np.asarray(obs.depth_m, dtype=np.float32)).numpy()[0]
        hand = np.asarray(obs.state)[:2] if obs.gripper_closed else None
        return something_to_pick(h, self._heightmap.cell_m, hand)

    @staticmethod
    def _end_state(rest: np.ndarray, obs) -> np.ndarray:
        """The robot's state where the queue ``rest`` ends (now, when it is empty)."""
        state = np.asarray(obs.state, dtype=np.float32).copy()
        if len(rest):
            state[:HAND_DIM] = normalised_to_world(rest[-1, :HAND_DIM])
            state[YAW_INDEX] = canonical_yaw(normalised_to_yaw(rest[-1, YAW_INDEX]))
            if rest[-1, -1] <= 0:
                state[-1] = GRIPPER_MAX_OPENING_M
        return state

    def feedback(self, result) -> None:
        """Count the waypoints that ran (``follow``; the padding beyond the queue is none of
        it), and with ``failure_memory`` tell the model the grasps that failed so far."""
        self.advance(int(result.record.valid.sum()))
        if self._memory is not None:
            self._memory.update(result)
            self.model.remember_failed(self._memory.failed)

    def advance(self, ran: int) -> None:
        """``ran`` waypoints of the last sequence ran (``follow`` counts them off its queue)."""
        if self.execution == "follow":
            self._queue.advance(ran)

    def remember(self, failed: np.ndarray) -> None:
        """The round's failed grasps so far, ``(n, 3)`` (with ``failure_memory``; the round
        loop's :class:`GraspMemory` or the environment's context)."""
        if self._memory is not None:
            self.model.remember_failed(np.asarray(failed, dtype=np.float32).reshape(-1, 3))


class EnvActing:
    """A TD3-BC family model acting in the ``grasp_cell`` environment (``lerobot-eval``, through
    its ``select_action``): one :class:`LearnedPolicy` per environment of the batch, told by the
    environment's context (:mod:`grasp_mars.rollout.context`) what the round loop
    tells it in ``grasp-mars-eval``: a new round and its seed, the waypoints that ran, the
    gripper's state and the failed grasps. The same decisions as ``grasp-mars-eval`` on the same
    rounds."""

    def __init__(self, model):
        self.model = model
        self.policies: list[LearnedPolicy] = []

    def reset(self) -> None:
        self.policies = []

    def act(self, batch: dict) -> torch.Tensor:
        """``(B, 80)``: each environment's ``(16, 5)`` sequence, flattened."""
        from types import SimpleNamespace

        from grasp_mars.data.lerobot_format import DEPTH_BYTES_IMAGE, bytes_to_depth

        for key in (DEPTH_BYTES_IMAGE, F.STATE, F.ENV_STATE):
            if key not in batch:
                raise ValueError(
                    f"the observation has no {key!r}: run grasp_mars policies in the grasp_cell "
                    "environment with --env.mode=sequence"
                )
        depth = bytes_to_depth(batch[DEPTH_BYTES_IMAGE].cpu().numpy())
        state = batch[F.STATE].cpu().numpy().astype(np.float32)
        context = batch[F.ENV_STATE].cpu().numpy()
        while len(self.policies) < len(depth):
            self.policies.append(LearnedPolicy(self.model))
        out = []
        for b, policy in enumerate(self.policies[: len(depth)]):
            c = read_context(context[b])
            if c.new_round:
                policy.start_round(c.policy_seed)
            else:
                policy.advance(c.waypoints_ran)
            policy.remember(c.failed)
            obs = SimpleNamespace(depth_m=depth[b], state=state[b], gripper_closed=c.gripper_closed)
            out.append(policy.select_sequence(obs).reshape(-1))
        return torch.as_tensor(np.stack(out))
