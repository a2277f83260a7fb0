"""The perception ceiling of the heightmap: the oracle's grasp rule on what the camera sees.

The privileged oracle (``grasp_mars.policies.scripted.OraclePolicy``) picks each object along
its narrowest slab under the finger pads and avoids objects whose neighbours lie in the
fingers' closing sweep, from the objects' true vertices. This script runs the same rule on the
connected blobs of the top-down heightmap of the one side-view depth image (each seen cell a
column down to the table; touching objects merge into one blob), so it needs no privileged
state, and evaluates it on the protocol's rounds:

    python scripts/heightmap_oracle.py --seed=0 --output_dir=outputs/eval/heightmap_oracle_s0

Measured 2026-12-16 (pile, 15 rounds): GSR 0.920 / 0.867 / 0.933 on evaluation seeds 0 / 1 / 2,
against 0.933 / 0.967 / 0.922 for the privileged oracle (results/analysis.md).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from scipy import ndimage

import grasp_mars.apps.evaluate as ev
from grasp_mars.constants import WORKSPACE_ORIGIN_WORLD_M
from grasp_mars.perception.heightmap import Heightmap
from grasp_mars.policies.factory import PolicySpec
from grasp_mars.policies.scripted import OraclePolicy


@dataclass
class Blob:
    name: str
    vertices_world_m: np.ndarray


class HeightmapOracle(OraclePolicy):
    name = "heightmap_oracle"

    def __init__(self, cells: int = 48, min_height_m: float = 0.01):
        super().__init__()
        self.hm, self.min_height_m = Heightmap(cells=cells), min_height_m

    def blobs(self, obs) -> list[Blob]:
        h = self.hm(obs.depth_m).numpy()[0]
        labels, n = ndimage.label(h > self.min_height_m)
        c = self.hm.cell_m
        corners = np.array([[-1, -1], [-1, 1], [1, -1], [1, 1]]) * (c / 2 - 1e-4)
        out = []
        for k in range(1, n + 1):
            ii, jj = np.nonzero(labels == k)
            if len(ii) < 3:
                continue
            x = WORKSPACE_ORIGIN_WORLD_M[0] + (ii + 0.5) * c
            y = WORKSPACE_ORIGIN_WORLD_M[1] + (jj + 0.5) * c
            top = np.stack([x, y, h[ii, jj]], 1)
            top = np.concatenate([top + np.r_[o, 0.0] for o in corners])  # the cells' extent
            floor = top * np.array([1.0, 1.0, 0.0])  # each cell a column down to the table
            # named by a 2 cm grid of its centre, so the oracle's failure memory carries over
            name = f"blob_{int(x.mean() / 0.02)}_{int(y.mean() / 0.02)}"
            out.append(Blob(name, np.concatenate([top, floor])))
        return out

    def choose(self, obs):
        return super().choose(SimpleNamespace(objects=self.blobs(obs)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="evaluation seed")
    ap.add_argument("--rounds", type=int, default=15, help="evaluation rounds")
    ap.add_argument("--layout", default="pile", help="pile | packed")
    ap.add_argument("--workers", type=int, default=2, help="evaluation worker processes")
    ap.add_argument("--output_dir", required=True, help="a new folder for the evaluation")
    args = ap.parse_args()
    ev.make_policy = lambda spec: HeightmapOracle()  # the evaluator, with this policy
    cfg = ev.EvalConfig(
        policy=PolicySpec(type="oracle"),
        rounds=args.rounds,
        seed=args.seed,
        output_dir=args.output_dir,
        workers=args.workers,
    )
    cfg.scene.layout = args.layout
    ev.evaluate(cfg)


if __name__ == "__main__":
    main()
