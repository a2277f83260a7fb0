"""Trained policies in the round loop: a TD3-BC family model -> ``select_sequence(obs)``.

The folder is self-contained (see :mod:`grasp_mars.policies.td3bc.modeling_td3bc`): the policy
encodes the rendered depth with its own encoder (and reads the robot's own state, the hand
position and the gripper's width, if it was trained to), decides, and returns the ``(16, 4)``
sequence: a model whose output is the hand alone (``(16, 3)``) follows the 4-phase sequence's
gripper commands (:func:`grasp_mars.control.action_space.with_schedule`).
Dense-observation policies also say how often they observe (``observe_every`` waypoints).
Build one from a folder with :func:`grasp_mars.policies.factory.make_policy`.
"""

from __future__ import annotations

import numpy as np
import torch

from grasp_mars.constants import HAND_DIM
from grasp_mars.control.action_space import with_schedule
from grasp_mars.data import features as F


class LearnedPolicy:
    """The round loop's interface around a trained TD3-BC policy."""

    def __init__(self, model, **acting):
        """``model``: a trained TD3-BC family policy (loaded from its folder, or in memory while
        training); ``acting``: settings of a mars_td3bc policy that override its own
        (``candidates``, ``refine_iters``, ``flip_average``; validated by its config)."""
        if model.name == "mars":
            raise ValueError(
                f"{model.config.pretrained_path or 'this model'} is a MARS action decoder, not a "
                "policy; train --policy.type=mars_td3bc on it and evaluate that"
            )
        if acting:
            model.set_acting(**acting)
        self.model = model.eval()
        self.name = model.config.type
        self.observe_every: int | None = model.config.dense_every_waypoints

    def use_camera(self, camera) -> None:
        """Refuse a camera other than the one the policy's training images came from (its
        encoder records it): the heightmap and the image features would both be wrong."""
        from grasp_mars.geometry import check_camera

        check_camera(camera, self.model.encoder.camera)

    def reset(self, rng: np.random.Generator) -> None:
        # deterministic, except candidate latents: drawn from the round's generator
        if getattr(self.model.config, "candidates", 0) > 0:
            self.model.reseed_candidates(int(rng.integers(2**31)))

    def select_sequence(self, obs) -> np.ndarray:
        depth = torch.as_tensor(np.asarray(obs.depth_m, dtype=np.float32))[None]
        expected = (self.model.encoder.config.height, self.model.encoder.config.width)
        if tuple(depth.shape[1:]) != expected:
            raise ValueError(
                f"the policy's encoder expects {expected} depth images, the camera gives "
                f"{tuple(depth.shape[1:])}"
            )
        batch = {F.DEPTH: depth}
        if self.model.config.robot_state:
            batch[F.STATE] = torch.as_tensor(np.asarray(obs.state, dtype=np.float32))[None]
        seq = self.model.predict_action_chunk(batch)[0].cpu().numpy()
        seq = seq.astype(np.float32)
        return with_schedule(seq) if seq.shape[-1] == HAND_DIM else seq
