"""A TD3-BC critic that reads the scene where the action grasps (``--policy.grasp_map=true``;
not in sfujim's TD3_BC.py, kept out of :mod:`grasp_mars.policies.td3bc.core`).

Whether a grasp succeeds is decided by what lies under the point where the decoded sequence
closes the gripper (waypoint 7 under the 4-phase commands): a local reading of the scene, the
same everywhere on the table. An MLP over a flat state and a latent learns that lookup from a
few thousand grasps no better than chance (the grasp issue's diagnostics: advantage AUC 0.51);
a small CNN on a crop of a top-down heightmap centred on the grasp point, heights relative to
the grasp height, learns it (held-out AUC 0.88 in the issue's check). So each twin Q is::

    Q(s, a) = q_local(crop of the heightmap around g(s, a), g_z) + q_global(s, a)

with ``g(s, a)`` the decoded grasp point in world metres (differentiable in the action, so the
actor's Q gradient moves the grasp towards better cells; for a policy that outputs the gripper
command, the waypoint where its sequence first closes, and ``q_local`` counts only for a
sequence that closes: one that carries what it holds, or waits, is valued by ``q_global``),
``q_local`` a CNN over the crop (translation-equivariant by construction: the same crop
anywhere gives the same value) and ``q_global`` sfujim's MLP over the state and the action
(what the crop cannot see: the rest of the sequence and the scene as a whole;
``--policy.grasp_map_global=state`` makes it an MLP over the state alone, a per-scene baseline,
so that only the crop ranks the actions of one scene, and ``none`` drops it). Training flips
each crop left-right and front-back at random (a mirrored scene under a mirrored gripper grasps
the same).

The critic's input state is ``[s (state_dim), heightmap (2 x cells x cells)]``: the policy
appends the heightmap of the observation's depth (:class:`~grasp_mars.perception.heightmap.
Heightmap`) to the encoder's state; the actor and the MARS decoder read ``s`` only.
"""

from __future__ import annotations

import torch
import torch.nn.functional as Fn
from torch import Tensor, nn

from grasp_mars.policies.td3bc.configuration_td3bc import GRASP_MAP_GLOBAL
from grasp_mars.policies.td3bc.core import mlp

HEIGHT_SCALE_M = 0.05
"""Heights enter the CNN in units of 5 cm (objects are at most ~8 cm tall)."""


class _LocalQ(nn.Module):
    """Crop ``(B, 3, k, k)`` -> ``(B, 1)``: three 3 x 3 convolutions (two of stride 2), a
    linear layer, and the grasp height."""

    def __init__(self, crop: int, channels: tuple[int, int, int] = (16, 32, 32), hidden=256):
        super().__init__()
        c1, c2, c3 = channels
        self.conv = nn.Sequential(
            nn.Conv2d(3, c1, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(c1, c2, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(c2, c3, 3, stride=2, padding=1),
            nn.ReLU(),
        )
        side = (((crop + 1) // 2) + 1) // 2
        self.head = mlp(c3 * side * side + 1, [hidden], 1)

    def forward(self, crop: Tensor, grasp_z: Tensor) -> Tensor:
        return self.head(torch.cat([self.conv(crop).flatten(1), grasp_z], 1))


class GraspMapCritic(nn.Module):
    """``heads`` values ``Q1, Q2, ... (s, a)`` = local crop value + global MLP value (module
    docstring); two are sfujim's twins, more make the min over them more pessimistic.

    ``grasp_point(state, action)`` gives the decoded grasp point ``(B, 3)`` in world metres
    from the critic's (normalised) state and the action; ``grid_coords`` maps world xy to the
    heightmap's grid_sample coordinates (:meth:`Heightmap.grid_coords`)."""

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        hidden: list[int],
        cells: int,
        crop: int,
        grasp_point,
        grid_coords,
        global_input: str = "state_action",
        heads: int = 2,
    ):
        super().__init__()
        if crop < 1 or crop % 2 == 0:
            raise ValueError(f"policy.grasp_map_crop must be odd and >= 1, got {crop}")
        if heads < 2:
            raise ValueError(f"policy.grasp_map_heads must be >= 2, got {heads}")
        self.state_dim, self.cells, self.crop, self.heads = state_dim, cells, crop, heads
        if global_input not in GRASP_MAP_GLOBAL:
            raise ValueError(f"unknown grasp-map global input {global_input!r}")
        self.global_input = global_input
        g_in = state_dim + (action_dim if global_input == "state_action" else 0)
        # local1, global1, local2, global2, ...: sfujim's twins' names for the first two heads
        for i in range(1, heads + 1):
            setattr(self, f"local{i}", _LocalQ(crop))
            if global_input != "none":
                setattr(self, f"global{i}", mlp(g_in, hidden, 1))
        # plain functions, not submodules: nothing of them enters the state dict
        self._fn = {"grasp_point": grasp_point, "grid_coords": grid_coords}
        k = (torch.arange(crop, dtype=torch.float32) - (crop - 1) / 2) * 2.0 / cells
        gx, gy = torch.meshgrid(k, k, indexing="xy")  # x = column (world y), y = row (world x)
        self.register_buffer("offsets", torch.stack([gx, gy], -1), persistent=False)
        self.augment = True
        self.flip_average = False
        """At acting time (not training), each crop's value is the mean over its four mirror
        images."""

    def split(self, state: Tensor) -> tuple[Tensor, Tensor]:
        """Critic state -> (s ``(B, state_dim)``, heightmap ``(B, 2, cells, cells)``)."""
        s, m = state[:, : self.state_dim], state[:, self.state_dim :]
        return s, m.reshape(-1, 2, self.cells, self.cells)

    def local_input(self, state: Tensor, action: Tensor) -> tuple[Tensor, Tensor, Tensor | None]:
        """The crop ``(B, 3, k, k)`` (height relative to the grasp, height, seen; heights in
        units of HEIGHT_SCALE_M) around the grasp point, its height ``(B, 1)``, and the grasp
        gate ``(B, 1)`` (None: every action grasps)."""
        _, hmap = self.split(state)
        g, gate = self._fn["grasp_point"](state, action)  # (B, 3) world metres
        return (*self._crops(hmap, g[:, None]), gate)

    def _crops(self, hmap: Tensor, g: Tensor) -> tuple[Tensor, Tensor]:
        """Crops of ``hmap (B, 2, cells, cells)`` at ``n`` grasp points per row ``g (B, n, 3)``
        -> ``(B * n, 3, k, k)`` and the grasp heights ``(B * n, 1)``, row-major in (B, n). Each
        heightmap is sampled where its own row's grasp points lie, so ``n`` candidates of one
        state never copy its heightmap."""
        b, n, _ = g.shape
        k = self.crop
        centre = self._fn["grid_coords"](g[..., :2].reshape(b * n, 2)).reshape(b, n, 1, 1, 2)
        grid = (centre + self.offsets).reshape(b, n * k, k, 2)
        crop = Fn.grid_sample(hmap, grid, align_corners=False, padding_mode="zeros")
        crop = crop.reshape(b, 2, n, k, k).transpose(1, 2).reshape(b * n, 2, k, k)
        h, seen = crop[:, :1], crop[:, 1:]
        gz = g.reshape(b * n, 3)[:, 2:3]
        rel = (h - gz[:, :, None, None]) / HEIGHT_SCALE_M
        x = torch.cat([rel, h / HEIGHT_SCALE_M, seen], 1)
        if self.training and self.augment:
            flip_r = torch.rand(b * n, device=x.device) < 0.5
            flip_c = torch.rand(b * n, device=x.device) < 0.5
            x = torch.where(flip_r[:, None, None, None], x.flip(2), x)
            x = torch.where(flip_c[:, None, None, None], x.flip(3), x)
        return x, gz / HEIGHT_SCALE_M

    def _global(self, s: Tensor, action: Tensor, i: int, n: int = 1) -> Tensor:
        """Head ``i``'s global term ``(B * n, 1)`` for ``n`` actions per state
        ``s (B, state_dim)`` (``action (B * n, action_dim)``); a state-only term is computed once
        per state."""
        if self.global_input == "none":
            return s.new_zeros(len(action), 1)
        net = getattr(self, f"global{i}")
        if self.global_input == "state":
            return net(s).repeat_interleave(n, 0)
        return net(torch.cat([s.repeat_interleave(n, 0) if n > 1 else s, action], 1))

    def _local(self, x: Tensor, gz: Tensor, i: int) -> Tensor:
        net = getattr(self, f"local{i}")
        if self.flip_average and not self.training:  # the mean over the crop's mirror images
            x4 = torch.cat([x, x.flip(2), x.flip(3), x.flip(2, 3)])
            return net(x4, gz.repeat(4, 1)).reshape(4, -1, 1).mean(0)
        return net(x, gz)

    def forward(self, state: Tensor, action: Tensor) -> tuple[Tensor, ...]:
        """One ``(B, 1)`` value per head (two: sfujim's Q1, Q2)."""
        return tuple(q.reshape(-1, 1) for q in self.score(state, action[:, None]))

    def Q1(self, state: Tensor, action: Tensor) -> Tensor:  # noqa: N802 (sfujim's name)
        x, gz, gate = self.local_input(state, action)
        local = self._local(x, gz, 1)
        local = local if gate is None else local * gate
        return local + self._global(self.split(state)[0], action, 1)

    def score(self, state: Tensor, actions: Tensor, heads: int | None = None) -> tuple[Tensor, ...]:
        """Each head's values ``(B, n)`` of ``n`` actions per state, ``actions (B, n,
        action_dim)``: the same values as ``forward`` on each state repeated ``n`` times,
        without repeating the heightmap (what ranking candidates at every decision costs).
        ``heads``: only the first this many (default all)."""
        b, n, d = actions.shape
        s, hmap = self.split(state)
        a = actions.reshape(b * n, d)
        g, gate = self._fn["grasp_point"](s.repeat_interleave(n, 0), a)
        x, gz = self._crops(hmap, g.reshape(b, n, 3))

        def local(i: int) -> Tensor:
            q = self._local(x, gz, i)
            return q if gate is None else q * gate

        return tuple(
            (local(i) + self._global(s, a, i, n)).reshape(b, n)
            for i in range(1, (heads or self.heads) + 1)
        )
