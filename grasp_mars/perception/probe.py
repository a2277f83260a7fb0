"""Does the state locate the objects? A linear (ridge) probe, pure numpy + scipy.

Why not regress the six position slots of ``privileged.objects`` directly: the slots
are in load order, and which object lands in slot k is random per round, so "the position of
slot k" is not a function of the image and no probe can learn it. The probe therefore regresses
a permutation-invariant target that *is* a function of the scene, linearly from the state: a
top-down **object heatmap** on a ``grid x grid`` lattice over the workspace, a Gaussian bump of
width ``sigma_m`` at each object on the table. Object positions are read back from the
predicted map as its K highest peaks (K = the number of objects, known from the mask),
refined by a weighted centroid, and matched to the true objects (Hungarian, scipy); the
reported figure is the mean xy distance of the matched pairs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from grasp_mars.constants import (
    OBJECT_POSE_SIZE,
    WORKSPACE_ORIGIN_WORLD_M,
    WORKSPACE_SIZE_M,
)


@dataclass
class ProbeConfig:
    """The heatmap probe."""

    grid: int = 24
    """Heatmap cells per side over the 30 cm workspace (1.25 cm cells)."""
    sigma_m: float = 0.015
    """Width of each object's Gaussian bump. With a perfect map, reading 6 random objects back
    errs by ~5 mm on average (close pairs merge); 16 cells / 2 cm: ~10 mm."""
    ridges: list[float] = field(default_factory=lambda: [1.0, 10.0, 100.0, 1000.0, 10000.0])
    """Ridge penalties tried (on standardised states); the one with the lowest heatmap error
    on a validation split of the training frames (their last fifth) is refitted on them all."""
    max_object_z_m: float = 0.12
    """Objects higher than this (carried by the gripper) are not probed."""


def objects_xy(env_state: np.ndarray, max_z_m: float) -> list[np.ndarray]:
    """Per frame, the ``(K, 2)`` xy of the objects present on the table in the workspace."""
    e = np.asarray(env_state).reshape(len(env_state), -1, OBJECT_POSE_SIZE)
    lo = np.asarray(WORKSPACE_ORIGIN_WORLD_M[:2])
    out = []
    for frame in e:
        keep = (frame[:, 7] > 0.5) & (frame[:, 2] < max_z_m)
        keep &= np.all((frame[:, :2] >= lo) & (frame[:, :2] <= lo + WORKSPACE_SIZE_M), axis=1)
        out.append(frame[keep, :2].astype(np.float64))
    return out


def cell_centers(grid: int) -> np.ndarray:
    """``(grid * grid, 2)`` world xy of the cell centres (row-major: x slow, y fast)."""
    step = WORKSPACE_SIZE_M / grid
    c = (np.arange(grid) + 0.5) * step
    xs, ys = np.meshgrid(
        c + WORKSPACE_ORIGIN_WORLD_M[0], c + WORKSPACE_ORIGIN_WORLD_M[1], indexing="ij"
    )
    return np.stack([xs.ravel(), ys.ravel()], 1)


def heatmaps(xy: list[np.ndarray], cfg: ProbeConfig) -> np.ndarray:
    """``(N, grid * grid)`` targets: sum of Gaussian bumps at each object."""
    centers = cell_centers(cfg.grid)
    out = np.zeros((len(xy), len(centers)))
    for n, pts in enumerate(xy):
        if len(pts):
            d2 = ((centers[None] - pts[:, None]) ** 2).sum(-1)
            out[n] = np.exp(-d2 / (2 * cfg.sigma_m**2)).sum(0)
    return out


@dataclass
class RidgeProbe:
    mean: np.ndarray
    std: np.ndarray
    weights: np.ndarray  # (D + 1, T)

    @classmethod
    def fit(cls, x: np.ndarray, y: np.ndarray, ridge: float) -> RidgeProbe:
        mean, std = x.mean(0), x.std(0) + 1e-6
        z = np.hstack([(x - mean) / std, np.ones((len(x), 1))])
        reg = ridge * np.eye(z.shape[1])
        reg[-1, -1] = 0.0  # no penalty on the bias
        w = np.linalg.solve(z.T @ z + reg, z.T @ y)
        return cls(mean, std, w)

    def predict(self, x: np.ndarray) -> np.ndarray:
        z = np.hstack([(x - self.mean) / self.std, np.ones((len(x), 1))])
        return z @ self.weights


def peaks_xy(heatmap: np.ndarray, k: int, cfg: ProbeConfig) -> np.ndarray:
    """The ``k`` highest local peaks of one predicted map, each refined by the weighted centroid
    of its 3 x 3 neighbourhood; ``(k, 2)`` world xy."""
    g = cfg.grid
    m = heatmap.reshape(g, g).copy()
    centers = cell_centers(g).reshape(g, g, 2)
    out = []
    for _ in range(k):
        i, j = np.unravel_index(np.argmax(m), m.shape)
        i0, i1, j0, j1 = max(i - 1, 0), min(i + 2, g), max(j - 1, 0), min(j + 2, g)
        w = np.clip(heatmap.reshape(g, g)[i0:i1, j0:j1], 0, None)
        c = centers[i0:i1, j0:j1]
        out.append((w[..., None] * c).sum((0, 1)) / w.sum() if w.sum() > 0 else centers[i, j])
        r = max(1, int(round(2 * cfg.sigma_m / (WORKSPACE_SIZE_M / g))))
        m[max(i - r, 0) : i + r + 1, max(j - r, 0) : j + r + 1] = -np.inf
    return np.asarray(out).reshape(-1, 2)


def matched_xy_errors(pred_maps: np.ndarray, true_xy: list[np.ndarray], cfg: ProbeConfig):
    """All matched-pair xy distances (metres) over the frames."""
    errs = []
    for m, pts in zip(pred_maps, true_xy, strict=True):
        if not len(pts):
            continue
        p = peaks_xy(m, len(pts), cfg)
        cost = np.linalg.norm(p[:, None] - pts[None], axis=-1)
        rows, cols = linear_sum_assignment(cost)
        errs.extend(cost[rows, cols])
    return np.asarray(errs)


def probe_states(
    states_train: np.ndarray,
    env_train: np.ndarray,
    states_test: np.ndarray,
    env_test: np.ndarray,
    cfg: ProbeConfig | None = None,
) -> dict:
    """Fit on the training frames, report on the held-out ones."""
    cfg = cfg or ProbeConfig()
    xy_train = objects_xy(env_train, cfg.max_object_z_m)
    xy_test = objects_xy(env_test, cfg.max_object_z_m)
    y_train = heatmaps(xy_train, cfg)
    y_test = heatmaps(xy_test, cfg)
    n_fit = int(0.8 * len(states_train))  # training frames are in episode order
    val_err = {}
    for lam in cfg.ridges:
        p = RidgeProbe.fit(states_train[:n_fit], y_train[:n_fit], lam)
        val_err[lam] = float(((p.predict(states_train[n_fit:]) - y_train[n_fit:]) ** 2).mean())
    best = min(val_err, key=val_err.get)
    probe = RidgeProbe.fit(states_train, y_train, best)
    pred = probe.predict(states_test)
    errs = matched_xy_errors(pred, xy_test, cfg)
    ss_res = ((pred - y_test) ** 2).sum()
    ss_tot = ((y_test - y_test.mean(0)) ** 2).sum()
    return {
        "xy_error_m": float(errs.mean()) if len(errs) else float("nan"),
        "xy_error_median_m": float(np.median(errs)) if len(errs) else float("nan"),
        "heatmap_r2": float(1 - ss_res / ss_tot) if ss_tot > 0 else float("nan"),
        "objects_probed": int(len(errs)),
        "ridge": best,
        "frames_train": int(len(states_train)),
        "frames_test": int(len(states_test)),
    }
