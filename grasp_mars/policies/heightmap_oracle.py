"""The oracle's grasp rule on what the camera sees (``--policy.type=heightmap_oracle``): the
perception ceiling of the one side-view depth image.

The privileged oracle (:class:`~grasp_mars.policies.scripted.OraclePolicy`) picks each object
along its narrowest slab under the finger pads and avoids objects whose neighbours lie in the
fingers' closing sweep, from the objects' true vertices. This policy runs the same rule on the
connected blobs of the top-down heightmap of the depth image (each seen cell a column down to
the table; touching objects merge into one blob), so it needs no privileged state. With a
turning wrist its yaw comes from the same search, on the blob: the axis of the second moments of
its top cells first, then every 15 degrees:

    grasp-mars-eval --policy.type=heightmap_oracle --seed=0 --workers=2
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from grasp_mars.constants import WORKSPACE_ORIGIN_WORLD_M
from grasp_mars.perception.heightmap import HEIGHTMAP_CELLS, Heightmap, blob_cells
from grasp_mars.policies.scripted import OracleConfig, OraclePolicy, wrist_of

BLOB_NAME_GRID_M = 0.02
"""A blob is named by this grid of its centre, so the oracle's failure memory carries over from
one observation to the next."""


@dataclass
class Blob:
    """What the oracle's rule reads of an object: a name and vertices (world, m)."""

    name: str
    vertices_world_m: np.ndarray


class HeightmapOraclePolicy(OraclePolicy):
    name = "heightmap_oracle"

    def __init__(self, config: OracleConfig | None = None, cells: int = HEIGHTMAP_CELLS):
        super().__init__(config)
        self.hm = Heightmap(cells=cells)

    def use_camera(self, camera) -> None:
        """The heightmap of the camera the depth comes from (any camera: a rule, not trained)."""
        if camera != self.hm.camera:
            self.hm = Heightmap(camera, cells=self.hm.cells)

    def blobs(self, obs) -> list[Blob]:
        """The heightmap's connected blobs of at least 3 cells, each cell a column from its top
        down to the table."""
        h = self.hm(obs.depth_m).numpy()[0]
        c = self.hm.cell_m
        corners = np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]]) * (c / 2 - 1e-4)
        out = []
        for ii, jj in blob_cells(h):
            x = WORKSPACE_ORIGIN_WORLD_M[0] + (ii + 0.5) * c
            y = WORKSPACE_ORIGIN_WORLD_M[1] + (jj + 0.5) * c
            top = np.stack([x, y, h[ii, jj]], 1)
            top = np.concatenate([top + np.r_[o, 0.0] for o in corners])  # the cells' extent
            floor = top * np.array([1.0, 1.0, 0.0])
            g = BLOB_NAME_GRID_M
            out.append(
                Blob(f"blob_{int(x.mean() / g)}_{int(y.mean() / g)}", np.concatenate([top, floor]))
            )
        return out

    def choose(self, obs, busy=frozenset()):
        seen = SimpleNamespace(objects=self.blobs(obs), wrist=wrist_of(obs))
        return super().choose(seen, busy)
