"""A variant of the TD3-BC critic (not in sfujim's TD3_BC.py): twin Q networks that also read
the encoder's feature map under the action's grasp point (``--policy.grasp_features=true``).
Kept out of :mod:`grasp_mars.policies.td3bc.core` so that file stays a pure diff to sfujim's."""

from __future__ import annotations

import torch
import torch.nn.functional as Fn
from torch import Tensor, nn

from grasp_mars.policies.td3bc.core import Critic, mlp


class GraspFeatureCritic(Critic):
    """Twin Q networks that also see the state's feature map around the action's grasp point.

    The state is the spatial encoder's ``(C, gh, gw)`` map over the depth image, flattened.
    ``grasp_uv(state, action)`` gives where the action closes the gripper, as ``(B, 2)``
    image coordinates in [-1, 1] (grid_sample's x = column, y = row); the critic gets the
    ``window x window`` cells around it, bilinearly sampled, next to s and a. Whether an object
    lies under the grasp point then becomes a local, nearly linear reading of the state,
    and the sampling is differentiable in the action, so the actor's Q gradient points the grasp
    at objects."""

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        hidden: list[int],
        map_shape: tuple[int, int, int],
        window: int,
        grasp_uv,
    ):
        nn.Module.__init__(self)
        c, gh, gw = map_shape
        if c * gh * gw != state_dim:
            raise ValueError(f"a {map_shape} feature map is not a {state_dim}-d state")
        self.map_shape = map_shape
        extra = c * window * window
        self.q1 = mlp(state_dim + action_dim + extra, hidden, 1)
        self.q2 = mlp(state_dim + action_dim + extra, hidden, 1)
        self._grasp = {"uv": grasp_uv}  # not a submodule: nothing of it enters the state dict
        k = torch.arange(window, dtype=torch.float32) - (window - 1) / 2
        gx, gy = torch.meshgrid(k * 2 / gw, k * 2 / gh, indexing="xy")
        self.register_buffer("offsets", torch.stack([gx, gy], -1), persistent=False)

    def local(self, state: Tensor, action: Tensor) -> Tensor:
        uv = self._grasp["uv"](state, action)
        grid = uv[:, None, None, :] + self.offsets[None]
        fmap = state.reshape(-1, *self.map_shape)
        return Fn.grid_sample(fmap, grid, align_corners=False, padding_mode="zeros").flatten(1)

    def forward(self, state: Tensor, action: Tensor) -> tuple[Tensor, Tensor]:
        sa = torch.cat([state, action, self.local(state, action)], 1)
        return self.q1(sa), self.q2(sa)

    def Q1(self, state: Tensor, action: Tensor) -> Tensor:  # noqa: N802
        return self.q1(torch.cat([state, action, self.local(state, action)], 1))
