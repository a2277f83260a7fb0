"""Trained policies in the round runner: a pretrained folder -> ``select_sequence(obs)``.

The folder is self-contained (see :mod:`grasp_mars.policies.td3bc.modeling_td3bc`): the policy
encodes the rendered depth with its own encoder, decides, and returns the ``(16, 3)`` sequence.
Dense-observation policies also say how often they observe (``observe_every`` waypoints).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from grasp_mars.data import features as F
from grasp_mars.policies.base import policy_type_of
from grasp_mars.policies.registry import POLICIES, model_class, register_all


def load_pretrained(path: str | Path):
    """Any grasp_mars pretrained folder (MARS or a TD3-BC policy), strictly checked."""
    kind = policy_type_of(path)
    if kind not in POLICIES:
        raise ValueError(f"{path} holds a {kind!r} policy, which grasp_mars cannot run")
    register_all()
    return model_class(kind).from_pretrained(path)


class LearnedPolicy:
    """The round runner's interface around a trained TD3-BC policy folder."""

    def __init__(
        self,
        path: str | Path | None = None,
        model=None,
        candidates: int | None = None,
        refine_iters: int | None = None,
        flip_average: bool | None = None,
    ):
        """From a folder, or (``model=``) from a policy in memory (evaluation while training).
        ``candidates``, ``refine_iters`` and ``flip_average`` override a mars_td3bc policy's
        own."""
        self.path = Path(path) if path is not None else None
        if model is None:
            model = load_pretrained(path)
        if model.name == "mars":
            raise ValueError(
                f"{path} is a MARS action decoder, not a policy; train "
                "--policy.type=mars_td3bc on it and evaluate that"
            )
        for flag, value in (("candidates", candidates), ("refine_iters", refine_iters)):
            if value is None:
                continue
            if model.config.type != "mars_td3bc":
                raise ValueError(
                    f"policy.{flag} applies to mars_td3bc policies, {path} is {model.config.type}"
                )
            if value < 0:
                raise ValueError(f"policy.{flag} must be >= 0, got {value}")
            setattr(model.config, flag, value)
        if flip_average is not None:
            if model.config.type != "mars_td3bc" or not model.config.grasp_map:
                raise ValueError(
                    f"policy.flip_average applies to mars_td3bc policies with a grasp-map "
                    f"critic, {path} is {model.config.type}"
                    + ("" if model.config.type != "mars_td3bc" else " without one")
                )
            model.config.flip_average = bool(flip_average)
            model.critic.flip_average = bool(flip_average)
        self.model = model.eval()
        self.name = model.config.type
        self.observe_every: int | None = model.config.dense_every_waypoints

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
        seq = self.model.predict_action_chunk({F.DEPTH: depth})[0]
        return seq.cpu().numpy().astype(np.float32)
