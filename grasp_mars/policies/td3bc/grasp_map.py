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

With the turning wrist the local term is fully convolutional (``--policy.grasp_map_net=fcn``,
the default): :class:`MapTrunk` reads the heightmap turned to the grasp's yaw (the jaws always
close along the same axis of its input, as VPG and the SE(2)-equivariant learners turn theirs),
and a small MLP per head reads its features at the grasp point beside the grasp height. In
training each value comes from a 21-cell crop sampled around the grasp point at its yaw, which
holds the trunk's whole 19-cell receptive field; when acting, :meth:`GraspMapCritic.value_maps`
runs the trunk once per observation over the whole workspace turned to each of
``grasp_map_yaw_bins`` yaws, and every candidate is read from those maps (bilinear in the
point, linear between the two nearest yaw bins), so ranking hundreds of candidates costs a
lookup each. On a grid node at a bin's yaw the map's value is the crop's, exactly
(``tests/test_grasp_map.py``). ``grasp_map_net=crop`` is the earlier CNN over an unturned crop,
flattened (it cannot see the yaw; the policies trained before the wrist turned).

The critic's input state is ``[s (state_dim), heightmap (2 x cells x cells)]``: the policy
appends the heightmap of the observation's depth (:class:`~grasp_mars.perception.heightmap.
Heightmap`) to the encoder's state; the actor and the MARS decoder read ``s`` only.
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import torch
import torch.nn.functional as Fn
from torch import Tensor, nn

from grasp_mars.constants import TABLE_TOP_Z_M, WORKSPACE_ORIGIN_WORLD_M, WORKSPACE_SIZE_M
from grasp_mars.policies.td3bc.configuration_td3bc import GRASP_MAP_GLOBAL
from grasp_mars.policies.td3bc.core import mlp

HEIGHT_SCALE_M = 0.05
"""Heights enter the CNN in units of 5 cm (objects are at most ~8 cm tall)."""
LOCAL_HIDDEN = 128
"""Hidden units of the fcn's value head (its features at the grasp point and the grasp height
-> one value)."""
CANVAS_MARGIN_CELLS = 8
"""The turned maps cover the workspace's diagonal and this many cells more."""
PROPOSAL_MIN_HEIGHT_M = 0.01
"""A node of the value maps proposes a grasp when the heightmap there is this far above the
table (over an object; :meth:`GraspMapCritic.top_poses`)."""
SUPPORT_MARGIN_M = 0.01
"""Acting, a grasp more than this outside the workspace (in the plane) is outside the data's
support (:meth:`GraspMapCritic.outside_support`): the recording policy picks inside it."""
SUPPORT_MAX_Z_M = 0.10
"""Acting, a grasp closing higher than this is outside the data's support (the recorded closes
lie at most at the uniform picks' 8 cm, or 5 cm below an object's top)."""
JAW_REACH_M = 0.045
"""Acting, a grasp with no object (a heightmap cell PROPOSAL_MIN_HEIGHT_M above the table)
within this of its point (half the open jaws' 8.9 cm) is outside the data's support: no
recorded grasp there held anything, and the map's value there is an extrapolation (measured
at 0.6, above the objects' own, under U{1..16} on the packed layout)."""
OUTSIDE_SUPPORT_PENALTY = 10.0
"""Acting, the local value a grasp outside the data's support loses: behind every grasp inside
it (the map's values lie in about [-1, 2]; outside, the zero padding's reading is an
extrapolation, measured to rank closes 30 cm up in the air first on the unseen family)."""
FAILURE_RADIUS_M = 0.03
"""With ``--policy.failure_memory``, a grasp this close (in the plane) to one that failed in the
round counts as that grasp again."""
PROPOSAL_POOL = 16
"""The separation's greedy pass looks at the best ``PROPOSAL_POOL * k`` nodes only."""
PROPOSAL_SEPARATION_M = 0.02
"""The maps' proposals lie at least this far apart in the plane (2 cm: different spots, not
one spot's neighbouring nodes)."""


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


class MapTrunk(nn.Module):
    """The fully convolutional local term's trunk: ``(N, 2, h, w)`` (height in units of
    HEIGHT_SCALE_M, seen) in the grasp's frame (rows along the jaws' closing axis at yaw 0, the
    world x) -> ``(N, features, (h + 1) // 2, (w + 1) // 2)``: a 3 x 3 convolution of stride
    2, three 3 x 3 convolutions at that stride (the second dilated by 2) and a 1 x 1 one.
    Output node ``j`` sits over input cell ``2 j``; its receptive field is RECEPTIVE_FIELD
    cells (11.9 cm at 48 cells, the 8.9 cm opening and the fingers)."""

    RECEPTIVE_FIELD = 19
    CROP = 21
    """Training crops' side: odd, centre on an output node ((CROP - 1) / 2 even), and the
    centre node's receptive field inside it, so zero padding never reaches its value."""

    def __init__(self, channels: int = 16, features: int = 32):
        super().__init__()
        c = channels
        self.features = features
        self.net = nn.Sequential(
            nn.Conv2d(2, c, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(c, c, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(c, c, 3, padding=2, dilation=2),
            nn.ReLU(),
            nn.Conv2d(c, c, 3, padding=1),
            nn.ReLU(),
            nn.Conv2d(c, features, 1),
        )

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


def _rotation(yaw: Tensor) -> Tensor:
    """``(...,)`` yaws -> ``(..., 2, 2)`` rotations of world xy."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    return torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)


class ValueMaps:
    """What :meth:`GraspMapCritic.value_maps` computed for ``B`` states: the trunk's features
    ``(B, R, F, m, m)`` over the workspace turned to each of ``R`` yaws ``(R,)``, the heightmaps
    ``(B, 2, cells, cells)`` (for the height under a point) and, where the maps were made, the
    height under each of their nodes ``(B, R, m, m)`` (for :meth:`GraspMapCritic.top_poses`;
    None in the scoring's trace, which does not read it) and where an object is in the jaws'
    reach."""

    def __init__(
        self,
        features: Tensor,
        hmap: Tensor,
        yaws: Tensor,
        heights: Tensor | None = None,
        reach: Tensor | None = None,
    ):
        self.features, self.hmap, self.yaws, self.heights = features, hmap, yaws, heights
        self.reach = reach
        """``(B, 1, cells, cells)``: 1 where an object lies within the open jaws' reach of the
        cell (:meth:`GraspMapCritic.value_maps`), or None."""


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
        net: str = "crop",
        yaw_bins: int = 12,
        trunk_channels: int = 16,
    ):
        super().__init__()
        if net not in ("crop", "fcn"):
            raise ValueError(f"unknown grasp-map net {net!r}")
        self.net, self.yaw_bins = net, int(yaw_bins)
        if net == "fcn":
            crop = MapTrunk.CROP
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
        if net == "fcn":  # one trunk, a head per value (as DrQ's twins share their encoder)
            self.trunk = MapTrunk(channels=trunk_channels)
        for i in range(1, heads + 1):
            if net == "fcn":
                setattr(self, f"local{i}", mlp(self.trunk.features + 2, [LOCAL_HIDDEN], 1))
            else:
                setattr(self, f"local{i}", _LocalQ(crop))
            if global_input != "none":
                setattr(self, f"global{i}", mlp(g_in, hidden, 1))
        # plain functions, not submodules: nothing of them enters the state dict
        self._fn = {"grasp_point": grasp_point, "grid_coords": grid_coords}
        k = (torch.arange(crop, dtype=torch.float32) - (crop - 1) / 2) * 2.0 / cells
        gx, gy = torch.meshgrid(k, k, indexing="xy")  # x = column (world y), y = row (world x)
        self.register_buffer("offsets", torch.stack([gx, gy], -1), persistent=False)
        # the fcn's crop in the grasp's frame, world metres: [i, j] = rows (along the jaws'
        # axis at yaw 0, world x) and columns (world y) about the grasp point
        self.cell_m = WORKSPACE_SIZE_M / cells
        r = (torch.arange(crop, dtype=torch.float32) - (crop - 1) / 2) * self.cell_m
        ri, rj = torch.meshgrid(r, r, indexing="ij")
        self.register_buffer("frame_offsets", torch.stack([ri, rj], -1), persistent=False)
        self._canvases: dict = {}
        self._executed = None
        self.augment = True
        self.flip_average = False
        """At acting time (not training), each crop's value is the mean over its four mirror
        images."""

    @property
    def canvas_cells(self) -> int:
        """Side of the turned maps in cells: the workspace's diagonal and a margin, odd, with
        the centre on an output node of the trunk (``(M - 1) / 2`` even)."""
        m = math.ceil(self.cells * math.sqrt(2)) + CANVAS_MARGIN_CELLS
        return m + (1 - m) % 4

    def split(self, state: Tensor) -> tuple[Tensor, Tensor]:
        """Critic state -> (s ``(B, state_dim)``, heightmap ``(B, 2, cells, cells)``)."""
        s, m = state[:, : self.state_dim], state[:, self.state_dim :]
        return s, m.reshape(-1, 2, self.cells, self.cells)

    # ---- the fully convolutional local term (net=fcn) ------------------------------------
    def _centre_xy(self, like: Tensor) -> Tensor:
        o = torch.as_tensor(WORKSPACE_ORIGIN_WORLD_M[:2], dtype=like.dtype, device=like.device)
        return o + WORKSPACE_SIZE_M / 2

    def _trunk_input(self, sampled: Tensor) -> Tensor:
        """Sampled (height m, seen) -> the trunk's channels (height in HEIGHT_SCALE_M, seen)."""
        return torch.cat([sampled[:, :1] / HEIGHT_SCALE_M, sampled[:, 1:]], 1)

    @staticmethod
    def _yaw(g: Tensor) -> Tensor:
        """The yaw of grasp poses ``(..., 3 or 4)`` (0 without one)."""
        return g[..., 3] if g.shape[-1] > 3 else g.new_zeros(g.shape[:-1])

    def crop_features(self, hmap: Tensor, g: Tensor) -> Tensor:
        """The trunk's features ``(B * n, F)`` at ``n`` grasp poses per state ``g (B, n, 4)``
        (world x, y, z metres, yaw radians), each from a CROP-cell crop sampled around its
        point in its frame (what training reads; flipped at random in training)."""
        b, n, _ = g.shape
        k = self.crop
        rot = _rotation(self._yaw(g).reshape(b * n))  # (N, 2, 2)
        off = self.frame_offsets.reshape(1, k * k, 2) @ rot.transpose(1, 2)  # (N, kk, 2)
        world = g[..., :2].reshape(b * n, 1, 2) + off
        grid = self._fn["grid_coords"](world).reshape(b, n * k, k, 2)
        crop = Fn.grid_sample(hmap, grid, align_corners=False, padding_mode="zeros")
        x = self._trunk_input(crop.reshape(b, 2, n, k, k).transpose(1, 2).reshape(b * n, 2, k, k))
        if self.training and self.augment:  # the parallel jaw is symmetric about both axes
            flip_r = torch.rand(b * n, device=x.device) < 0.5
            flip_c = torch.rand(b * n, device=x.device) < 0.5
            x = torch.where(flip_r[:, None, None, None], x.flip(2), x)
            x = torch.where(flip_c[:, None, None, None], x.flip(3), x)
        c = (k - 1) // 4  # the centre output node
        return self.trunk(x)[:, :, c, c]

    @torch.no_grad()
    def value_maps(self, state: Tensor) -> ValueMaps | None:
        """The fcn's trunk over the whole workspace turned to each of ``yaw_bins`` yaws
        (-pi/2 + r pi / R), once per state: what :meth:`score` reads every candidate from.
        None for the crop net (it has no map)."""
        if self.net != "fcn":
            return None
        _, hmap = self.split(state)
        b, r, m = len(hmap), self.yaw_bins, self.canvas_cells
        yaws, grid = self._canvas(hmap)
        can = Fn.grid_sample(hmap, grid.expand(b, -1, -1, -1), align_corners=False)
        x = self._trunk_input(can.reshape(b, 2, r, m, m).transpose(1, 2).reshape(b * r, 2, m, m))
        # channels-last: the same values, faster on one core (make bench)
        feat = self.trunk(x.contiguous(memory_format=torch.channels_last)).contiguous()
        n = feat.shape[-1]
        heights = can[:, 0].reshape(b, r, m, m)[:, :, ::2, ::2]  # output node j over cell 2 j
        on = (hmap[:, :1] > TABLE_TOP_Z_M + PROPOSAL_MIN_HEIGHT_M).to(hmap.dtype)
        k = 2 * math.ceil(JAW_REACH_M / self.cell_m) + 1
        reach = Fn.max_pool2d(on, (k, 1), stride=1, padding=(k // 2, 0))  # separable: the
        reach = Fn.max_pool2d(reach, (1, k), stride=1, padding=(0, k // 2))  # same max, faster
        return ValueMaps(feat.reshape(b, r, -1, n, n), hmap, yaws, heights, reach)

    def node_world(self, maps: ValueMaps) -> Tensor:
        """World xy ``(R, m, m, 2)`` of every node of ``maps``' turned maps (computed once per
        shape, dtype and device)."""
        r, n = maps.features.shape[1], maps.features.shape[-1]
        like = maps.features
        key = ("nodes", r, n, like.dtype, like.device)
        if key not in self._canvases:
            self._canvases[key] = self._node_world(maps.yaws.to(like), n)
        return self._canvases[key]

    def _node_world(self, yaws: Tensor, n: int) -> Tensor:
        r, like = len(yaws), yaws
        side = (torch.arange(n, dtype=like.dtype, device=like.device) - (n - 1) / 2) * (
            2 * self.cell_m
        )
        fi, fj = torch.meshgrid(side, side, indexing="ij")
        frame = torch.stack([fi, fj], -1).reshape(1, n * n, 2)
        world = self._centre_xy(like) + frame @ _rotation(yaws).transpose(1, 2)
        return world.reshape(r, n, n, 2)

    @torch.no_grad()
    def top_poses(
        self,
        maps: ValueMaps,
        k: int,
        separation_m: float = PROPOSAL_SEPARATION_M,
        heads: int | None = None,
        avoid: Tensor | None = None,
        turns: bool = True,
    ) -> tuple[Tensor, Tensor]:
        """The ``k`` best grasp poses of each state's maps ``(B, k, 4)`` (world x, y, z, yaw)
        and which are real ``(B, k)`` bool (False: padding, fewer were found): over every node
        of every yaw bin inside the workspace and over an object (at least
        PROPOSAL_MIN_HEIGHT_M above the table), the grasp GRASP_DEPTH_M below the height there
        (as the recording policy's depth picks; no lower than MIN_TCP_Z_M), ranked by the min
        of the first ``heads`` local heads (default all), greedily at least ``separation_m``
        apart in the plane. Only the local term: a map's reading of the grasp itself.
        ``avoid`` ``(n, 2)``: world xy of failed grasps; nodes within FAILURE_RADIUS_M of one
        come after every other node. ``turns=False`` (a fixed wrist): the bin nearest yaw 0
        alone."""
        from grasp_mars.policies.scripted import GRASP_DEPTH_M, MIN_TCP_Z_M

        if maps.heights is None:
            raise ValueError("these value maps carry no node heights (made by value_maps?)")
        b, r, f, n, _ = maps.features.shape
        world = self.node_world(maps)  # (R, n, n, 2)
        lo = torch.as_tensor(WORKSPACE_ORIGIN_WORLD_M[:2]).to(world)
        inside = ((world >= lo) & (world <= lo + WORKSPACE_SIZE_M)).all(-1)  # (R, n, n)
        if not turns:
            inside = inside & (torch.arange(r) == maps.yaws.abs().argmin())[:, None, None]
        poses = maps.features.new_zeros(b, k, 4)
        real = torch.zeros(b, k, dtype=torch.bool, device=poses.device)
        yaws = maps.yaws.to(world)
        for row in range(b):
            h = maps.heights[row]
            idx = (inside & (h > TABLE_TOP_Z_M + PROPOSAL_MIN_HEIGHT_M)).nonzero()  # (N, 3)
            if len(idx) == 0:
                continue
            ri, ii, jj = idx.unbind(1)
            feat = maps.features[row].permute(0, 2, 3, 1)[ri, ii, jj]  # (N, F)
            hz = h[ri, ii, jj][:, None]
            gz = (hz - GRASP_DEPTH_M).clamp_min(MIN_TCP_Z_M)
            x = torch.cat([feat, gz / HEIGHT_SCALE_M, (gz - hz) / HEIGHT_SCALE_M], 1)
            value = torch.stack(
                [getattr(self, f"local{i}")(x)[:, 0] for i in range(1, (heads or self.heads) + 1)]
            ).amin(0)
            xy = world[ri, ii, jj]  # (N, 2)
            if avoid is not None and len(avoid):  # behind every node away from a failure
                near = torch.cdist(xy, avoid.to(world)) < FAILURE_RADIUS_M
                value = value - 1e3 * near.sum(1)
            order = value.topk(min(len(value), PROPOSAL_POOL * k)).indices
            far = (torch.cdist(xy[order], xy[order]) >= separation_m).cpu().numpy()
            chosen: list[int] = []
            for c in range(len(order)):  # greedy, best first
                if far[c, chosen].all():
                    chosen.append(c)
                    if len(chosen) == k:
                        break
            sel = order[torch.as_tensor(chosen, dtype=torch.long, device=poses.device)]
            poses[row, : len(sel)] = torch.cat([xy[sel], gz[sel], yaws[ri[sel], None]], 1)
            real[row, : len(sel)] = True
        return poses, real

    def _canvas(self, like: Tensor) -> tuple[Tensor, Tensor]:
        """The bins' yaws ``(R,)`` and the turned maps' sampling grid ``(1, R * m, m, 2)`` into
        the heightmap (computed once per dtype and device)."""
        k = (self.yaw_bins, like.dtype, like.device)
        if k not in self._canvases:
            r, m = self.yaw_bins, self.canvas_cells
            yaws = torch.arange(r, dtype=like.dtype, device=like.device) * (math.pi / r)
            yaws = yaws - math.pi / 2
            side = (
                torch.arange(m, dtype=like.dtype, device=like.device) - (m - 1) / 2
            ) * self.cell_m
            fi, fj = torch.meshgrid(side, side, indexing="ij")
            frame = torch.stack([fi, fj], -1).reshape(1, m * m, 2)
            world = self._centre_xy(like) + frame @ _rotation(yaws).transpose(1, 2)  # (R, mm, 2)
            self._canvases[k] = (yaws, self._fn["grid_coords"](world).reshape(1, r * m, m, 2))
        return self._canvases[k]

    def read_features(self, maps: ValueMaps, g: Tensor) -> Tensor:
        """The maps' features ``(B * n, F)`` at grasp poses ``g (B, n, 4)``: bilinear at the
        point in each bin's frame, linear between the two bins nearest its yaw (mod pi)."""
        b, n, _ = g.shape
        _, r, f, m, _ = maps.features.shape
        rel = g[..., :2] - self._centre_xy(g)  # (B, n, 2)
        frame = torch.einsum("bnk,rkl->brnl", rel, _rotation(maps.yaws.to(g)))  # R^T rel
        grid = (frame / (self.cell_m * (m - 1))).flip(-1)  # x = column (frame j), y = row
        read = Fn.grid_sample(
            maps.features.reshape(b * r, f, m, m),
            grid.reshape(b * r, n, 1, 2).contiguous(),  # (a strided grid samples 7x slower)
            align_corners=True,
            padding_mode="zeros",
        ).reshape(b, r, f, n)
        read = read.permute(0, 3, 1, 2)  # (B, n, R, F)
        t = torch.remainder(self._yaw(g) + math.pi / 2, math.pi) / (math.pi / r)
        lo = torch.floor(t)
        w = (t - lo)[..., None]
        r0 = lo.long() % r
        r1 = (r0 + 1) % r
        pick = lambda idx: read.gather(2, idx[..., None, None].expand(b, n, 1, f))[:, :, 0]  # noqa: E731
        return ((1 - w) * pick(r0) + w * pick(r1)).reshape(b * n, f)

    def _local_terms(self, hmap: Tensor, g: Tensor, maps: ValueMaps | None = None):
        """``head i -> (B * n, 1)`` local values at grasp poses ``g (B, n, d)``: the crop net's,
        or the fcn's from its crops (training) or from ``maps`` (acting)."""
        b, n, d = g.shape
        if self.net == "crop":
            x, gz = self._crops(hmap, g)
            return lambda i: self._local(x, gz, i)
        feat = self.read_features(maps, g) if maps is not None else self.crop_features(hmap, g)
        gz = g.reshape(b * n, d)[:, 2:3]
        centre = self._fn["grid_coords"](g[..., :2]).reshape(b, n, 1, 2)
        h = Fn.grid_sample(hmap[:, :1], centre, align_corners=False, padding_mode="zeros")
        h = h.reshape(b * n, 1)
        x = torch.cat([feat, gz / HEIGHT_SCALE_M, (gz - h) / HEIGHT_SCALE_M], 1)
        return lambda i: getattr(self, f"local{i}")(x)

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
        b, n, d = g.shape
        k = self.crop
        centre = self._fn["grid_coords"](g[..., :2].reshape(b * n, 2)).reshape(b, n, 1, 1, 2)
        grid = (centre + self.offsets).reshape(b, n * k, k, 2)
        crop = Fn.grid_sample(hmap, grid, align_corners=False, padding_mode="zeros")
        crop = crop.reshape(b, 2, n, k, k).transpose(1, 2).reshape(b * n, 2, k, k)
        h, seen = crop[:, :1], crop[:, 1:]
        gz = g.reshape(b * n, d)[:, 2:3]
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
        if n == 1:
            return net(torch.cat([s, action], 1))
        # the first layer's state half once per state (W [s, a] = W_s s + W_a a), not per action
        first, d = net[0], s.shape[1]
        h = Fn.linear(s, first.weight[:, :d]).repeat_interleave(n, 0)
        return net[1:](h + Fn.linear(action, first.weight[:, d:], first.bias))

    def _local(self, x: Tensor, gz: Tensor, i: int) -> Tensor:
        net = getattr(self, f"local{i}")
        if self.flip_average and not self.training:  # the mean over the crop's mirror images
            x4 = torch.cat([x, x.flip(2), x.flip(3), x.flip(2, 3)])
            return net(x4, gz.repeat(4, 1)).reshape(4, -1, 1).mean(0)
        return net(x, gz)

    @staticmethod
    def outside_support(g: Tensor) -> Tensor:
        """``(N, 1)`` 1.0 where grasp poses ``g (N, >= 3)`` (world metres) close where the
        recorded grasps never did (outside the workspace by more than SUPPORT_MARGIN_M in the
        plane, or above SUPPORT_MAX_Z_M), else 0.0."""
        lo = torch.as_tensor(WORKSPACE_ORIGIN_WORLD_M[:2], dtype=g.dtype, device=g.device)
        xy = g[:, :2]
        out = (xy < lo - SUPPORT_MARGIN_M) | (xy > lo + WORKSPACE_SIZE_M + SUPPORT_MARGIN_M)
        return (out.any(1, keepdim=True) | (g[:, 2:3] > SUPPORT_MAX_Z_M)).to(g.dtype)

    @contextmanager
    def executed(self, action: Tensor, poses: Tensor, gates: Tensor | None):
        """Within it, :meth:`forward` of this very ``action`` tensor (the recorded batch's, as
        TD3's critic loss passes it) values the executed grasp poses ``(B, 4)`` and gates
        ``(B, 1)`` instead of decoding the action's: the data's own grasps, exactly where they
        happened (a latent's decoding may put the grasp elsewhere). Q1 (the actor's loss) and
        every other action decode as before."""
        self._executed = (action, poses, gates)
        try:
            yield
        finally:
            self._executed = None

    def forward(self, state: Tensor, action: Tensor) -> tuple[Tensor, ...]:
        """One ``(B, 1)`` value per head (two: sfujim's Q1, Q2)."""
        ex = self._executed
        if ex is not None and action is ex[0]:
            s, hmap = self.split(state)
            terms = self._local_terms(hmap, ex[1][:, None])
            gate = ex[2]
            return tuple(
                (terms(i) if gate is None else terms(i) * gate) + self._global(s, action, i)
                for i in range(1, self.heads + 1)
            )
        return tuple(q.reshape(-1, 1) for q in self.score(state, action[:, None]))

    def Q1(self, state: Tensor, action: Tensor) -> Tensor:  # noqa: N802 (sfujim's name)
        s, hmap = self.split(state)
        g, gate = self._fn["grasp_point"](state, action)
        local = self._local_terms(hmap, g[:, None])(1)
        local = local if gate is None else local * gate
        return local + self._global(s, action, 1)

    def score(
        self,
        state: Tensor,
        actions: Tensor,
        heads: int | None = None,
        maps: ValueMaps | None = None,
    ) -> tuple[Tensor, ...]:
        """Each head's values ``(B, n)`` of ``n`` actions per state, ``actions (B, n,
        action_dim)``: the same values as ``forward`` on each state repeated ``n`` times,
        without repeating the heightmap (what ranking candidates at every decision costs).
        ``heads``: only the first this many (default all). ``maps``: the fcn's
        :meth:`value_maps` of these states, read instead of running the trunk per candidate."""
        b, n, d = actions.shape
        s, hmap = self.split(state)
        a = actions.reshape(b * n, d)
        g, gate = self._fn["grasp_point"](s, a)  # n actions per state: decoded as such
        terms = self._local_terms(hmap, g.reshape(b, n, -1), maps)
        outside = None
        if maps is not None:
            outside = self.outside_support(g)
            if maps.reach is not None:  # nothing within the open jaws' reach: nothing to hold
                centre = self._fn["grid_coords"](g[:, :2]).reshape(b, n, 1, 2)
                near = Fn.grid_sample(  # beyond the edge (within the margin): the edge's
                    maps.reach, centre, mode="nearest", padding_mode="border", align_corners=False
                )
                outside = torch.maximum(outside, 1.0 - near.reshape(b * n, 1))

        def local(i: int) -> Tensor:
            q = terms(i)
            if outside is not None:  # acting: no trust where the data never grasped
                q = q - OUTSIDE_SUPPORT_PENALTY * outside
            return q if gate is None else q * gate

        return tuple(
            (local(i) + self._global(s, a, i, n)).reshape(b, n)
            for i in range(1, (heads or self.heads) + 1)
        )
