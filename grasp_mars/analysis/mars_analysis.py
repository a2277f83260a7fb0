"""``grasp-mars-analyze-mars``: how good is a trained MARS latent space?

    grasp-mars-analyze-mars --policy.path=outputs/mars --dataset.root=D2 --output_dir=outputs/an

On the held-out chunks (the last ``val_fraction`` of episodes; by default the split the model
was trained with):

* ``recon_error_cm``: mean Euclidean hand-position error of the decoded sequence (z = the
  encoder's mean) against the recorded one, over executed waypoints, in world centimetres;
* ``latent_delta_spearman``: Spearman rank correlation between pairwise latent distances
  ``|z_i - z_j|`` and pairwise effect distances ``|delta_i - delta_j|`` (delta = s_{t+c} - s_t,
  normalised), over chunks that have a next observation: do sequences with similar effects
  sit close in z?
* ``gripper_command_accuracy``: with the gripper channel (``--policy.action_dim=4``), the
  share of executed waypoints whose decoded command (closed above 0) is the recorded one; None
  without it;
* ``dynamics_error``: the dynamics loss term (Eq. 7, the mean L2 norm of delta_hat - delta in
  normalised state units, as in training's ``dyn``), over chunks with a next observation;
  None for a model without the dynamics head;
* ``tsne.png``: a t-SNE of the latents coloured by ``|delta|`` (the paper's Fig. 6).

Writes ``mars_analysis.json``, ``mars_analysis.md`` and ``tsne.png``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from grasp_mars.constants import HAND_DIM
from grasp_mars.control.action_space import normalised_to_world
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.io import UserError, markdown_table, prepare_output_dir, versions, write_json
from grasp_mars.policies.mars import MarsPolicy
from grasp_mars.policies.mars.data import encode_latents, load_mars_data
from grasp_mars.policies.mars.modeling_mars import dynamics_error


@dataclass
class PolicyPath:
    """A trained model folder."""

    path: str | None = None
    """Pretrained folder (config.json + model.safetensors), e.g. grasp-mars-train's output_dir."""


@dataclass
class AnalyzeMarsConfig:
    """Analyse a MARS latent space on a dataset's held-out chunks."""

    policy: PolicyPath = field(default_factory=PolicyPath)
    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    output_dir: str | None = None
    """Folder for the results (must not exist or be empty)."""
    val_fraction: float | None = None
    """Share of episodes held out; default the one the model was trained with (else 0.1)."""
    pairs_points: int = 600
    """Held-out chunks used for the pairwise rank correlation (all pairs among them)."""
    tsne_points: int = 1500
    """Held-out chunks shown in the t-SNE plot."""
    seed: int = 0
    """Seed of the subsampling and of the t-SNE."""


def _pairwise(x: np.ndarray) -> np.ndarray:
    iu = np.triu_indices(len(x), k=1)
    d = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    return d[iu]


def latent_delta_spearman(z: np.ndarray, delta: np.ndarray) -> float:
    """Spearman correlation of pairwise distances in z and in delta (NaN under 3 points)."""
    from scipy.stats import spearmanr

    if len(z) < 3:
        return float("nan")
    return float(spearmanr(_pairwise(z), _pairwise(delta)).statistic)


def _val_fraction(cfg: AnalyzeMarsConfig) -> float:
    """``--val_fraction``, or the MARS run's own (its held-out episodes), or 0.1."""
    val_fraction = cfg.val_fraction
    train_cfg = Path(cfg.policy.path) / "train_config.json"
    if val_fraction is None:
        val_fraction = (
            json.loads(train_cfg.read_text()).get("val_fraction", 0.1)
            if train_cfg.is_file()
            else 0.1
        )
    if not 0 < val_fraction < 1:
        raise UserError(f"val_fraction must be in (0, 1), got {val_fraction}")
    return val_fraction


def _reconstruction(policy: MarsPolicy, data, held: np.ndarray):
    """The held-out chunks' latents (z, v), the state deltas, the dynamics prediction and the
    reconstruction error (m) of every waypoint."""
    with torch.no_grad():
        z, v = encode_latents(policy, data, held, sample=False)
        b = data.batch(held)
        u_hat, delta_hat = policy.decode_latent(
            b["state"], torch.as_tensor(z), torch.as_tensor(v) if policy.config.use_scale else None
        )
        u_hat = u_hat.clamp(-1, 1).cpu().numpy()
        delta = (
            policy.normalize_state(b["next_state"]) - policy.normalize_state(b["state"])
        ).numpy()
    actions = data.chunks.waypoints(u_hat.shape[-1])[held]
    hand, hand_hat = actions[..., :HAND_DIM], u_hat[..., :HAND_DIM]
    err_m = np.linalg.norm(normalised_to_world(hand_hat) - normalised_to_world(hand), axis=-1)
    # a model with the gripper channel: whether each decoded command is the recorded one
    gripper_ok = None
    if u_hat.shape[-1] > HAND_DIM:
        gripper_ok = (u_hat[..., -1] > 0) == (actions[..., -1] > 0)
    return z, v, delta, delta_hat, err_m, gripper_ok


def analyze_mars(cfg: AnalyzeMarsConfig) -> dict:
    if not cfg.policy.path or not cfg.dataset.root or not cfg.output_dir:
        raise UserError("--policy.path, --dataset.root and --output_dir are required")
    policy = MarsPolicy.from_pretrained(cfg.policy.path)
    val_fraction = _val_fraction(cfg)
    data = load_mars_data(cfg.dataset.root, policy.config, policy.config.device or "cpu")
    _, held = data.chunks.split_by_episode(val_fraction)
    if len(held) < 2:
        raise UserError(f"dataset {cfg.dataset.root} has too few held-out chunks")
    out = prepare_output_dir(cfg.output_dir)
    rng = np.random.default_rng(cfg.seed)
    z, v, delta, delta_hat, err_m, gripper_ok = _reconstruction(policy, data, held)
    mask = data.chunks.mask[held]
    per_step = [float(err_m[mask[:, k], k].mean() * 100) for k in range(mask.shape[1])]
    errs = err_m[mask]
    has_next = data.chunks.next_start[held] >= 0
    pick = np.flatnonzero(has_next)
    pick = rng.choice(pick, size=min(cfg.pairs_points, len(pick)), replace=False)
    rho = latent_delta_spearman(z[pick], delta[pick])
    bounds = (z >= policy.latent_low.numpy()) & (z <= policy.latent_high.numpy())
    dyn_err = None
    if delta_hat is not None:  # the loss's dyn term (Eq. 7) on the held-out chunks
        dyn_err = float(
            dynamics_error(delta_hat, torch.as_tensor(delta), torch.as_tensor(has_next))
        )
    result = {
        "policy_path": str(Path(cfg.policy.path).resolve()),
        "variant": policy.config.variant,
        "latent_dim": policy.config.latent_dim,
        "dataset_root": str(Path(cfg.dataset.root).resolve()),
        "held_out_chunks": int(len(held)),
        "held_out_waypoints": int(mask.sum()),
        "recon_error_cm": float(errs.mean() * 100),
        "recon_error_median_cm": float(np.median(errs) * 100),
        "recon_error_p90_cm": float(np.percentile(errs, 90) * 100),
        "recon_error_per_waypoint_cm": per_step,
        "gripper_command_accuracy": None if gripper_ok is None else float(gripper_ok[mask].mean()),
        "latent_delta_spearman": rho,
        "spearman_chunks": int(len(pick)),
        "dynamics_error": dyn_err,
        "held_out_latents_inside_bounds": float(np.mean(np.all(bounds, axis=1))),
        "scale_v": {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max())},
        "config": asdict(cfg) | {"val_fraction": val_fraction},
        "versions": versions(),
    }
    tsne_idx = rng.choice(len(held), size=min(cfg.tsne_points, len(held)), replace=False)
    _tsne_plot(
        z[tsne_idx],
        np.linalg.norm(delta[tsne_idx], axis=1),
        has_next[tsne_idx],
        out / "tsne.png",
        f"MARS latents ({policy.config.variant}), colour = |delta|",
        cfg.seed,
    )
    result["tsne_png"] = str(out / "tsne.png")
    write_json(out / "mars_analysis.json", result)
    _write_table(out, result)
    print(f"wrote {out / 'mars_analysis.json'} and {out / 'tsne.png'}")
    return result


def _write_table(out: Path, result: dict) -> None:
    table = markdown_table(
        ["variant", "recon error (cm)", "median (cm)", "latent-delta Spearman", "held-out chunks"],
        [
            [
                result["variant"],
                result["recon_error_cm"],
                result["recon_error_median_cm"],
                result["latent_delta_spearman"],
                result["held_out_chunks"],
            ]
        ],
    )
    (out / "mars_analysis.md").write_text(table)
    print(table, end="")


def _tsne_plot(z, colour, has_next, path: Path, title: str, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE

    perplexity = float(min(30.0, max(1.0, (len(z) - 1) / 3)))
    emb = TSNE(n_components=2, perplexity=perplexity, init="pca", random_state=seed).fit_transform(
        z
    )
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    sc = ax.scatter(emb[has_next, 0], emb[has_next, 1], c=colour[has_next], s=6, cmap="viridis")
    if (~has_next).any():
        ax.scatter(emb[~has_next, 0], emb[~has_next, 1], c="lightgrey", s=6, label="round's end")
        ax.legend(loc="best", fontsize=7)
    fig.colorbar(sc, ax=ax, label="|s_{t+c} - s_t| (normalised)")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
