"""``grasp-mars-replay``: a Rerun ``.rrd`` of one evaluated round or one dataset episode.

    grasp-mars-replay --eval_dir=outputs/eval/X --round=3 --output=round3.rrd
    grasp-mars-replay --dataset.root=datasets/random_pile --episode=0 --output=ep0.rrd

An evaluated round is simulated again from its ``eval_info.json`` (evaluation is deterministic:
the same config and seed give the same round), with the replay observer attached. Open the file
with ``rerun FILE.rrd``; the entities are listed in :mod:`grasp_mars.rollout.replay`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import draccus
import numpy as np

from grasp_mars.apps.evaluate import EvalConfig, cell_config
from grasp_mars.cell import GraspCell
from grasp_mars.data import features as F
from grasp_mars.data.loading import DatasetSpec, read_columns
from grasp_mars.io import UserError, read_json_dict
from grasp_mars.policies.factory import make_policy
from grasp_mars.rollout.loop import run_round
from grasp_mars.rollout.replay import RoundReplay, log_episode


@dataclass
class ReplayConfig:
    """Write a Rerun replay."""

    eval_dir: str | None = None
    """An evaluation's output_dir (with eval_info.json) whose round to replay."""
    round: int = 0
    """Round index within that evaluation."""
    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    episode: int = 0
    """Episode index within the dataset (when --dataset.root is given)."""
    output: str | None = None
    """The .rrd file to write (must not exist)."""


def replay(cfg: ReplayConfig) -> Path:
    if bool(cfg.eval_dir) == bool(cfg.dataset.root):
        raise UserError("give either --eval_dir or --dataset.root")
    if not cfg.output:
        raise UserError("--output is required")
    out = Path(cfg.output)
    if out.exists():
        raise FileExistsError(f"{out} already exists; choose another file")
    if cfg.dataset.root:
        path = episode_replay(cfg.dataset.root, cfg.episode, out)
        print(f"wrote {path}")
        return path
    info_path = Path(cfg.eval_dir) / "eval_info.json"
    if not info_path.is_file():
        raise UserError(f"{cfg.eval_dir} has no eval_info.json")
    info = read_json_dict(info_path, "evaluation")
    try:
        ecfg = draccus.decode(EvalConfig, info["config"])
    except Exception as e:  # draccus raises its own decoding errors
        raise UserError(f"{info_path} has no usable config ({str(e).splitlines()[-1]})") from None
    if not 0 <= cfg.round < ecfg.rounds:
        raise UserError(f"round must be in 0..{ecfg.rounds - 1}, got {cfg.round}")
    policy = make_policy(ecfg.policy)
    cell = GraspCell(cell_config(ecfg))
    observer = RoundReplay(cell, out, f"round_{cfg.round}")
    result = run_round(cell, policy, ecfg.seed, cfg.round, ecfg.interval, [observer])
    observer.close()
    cell.close()
    recorded = info["per_round"][cfg.round]
    same = (result.successes, result.removed) == (recorded["successes"], recorded["removed"])
    print(
        f"wrote {out} (round {cfg.round}: {result.successes}/{result.attempts} grasps, "
        f"{result.removed} removed{'' if same else '; differs from eval_info.json'})"
    )
    return out


def episode_replay(root: str | Path, episode: int, path: str | Path) -> Path:
    """An ``.rrd`` of dataset episode ``episode``: depth at fresh frames, hand path, actions,
    objects (from the environment state), gripper closure and reward."""
    keys = [F.DEPTH, F.SIM_TIME, F.FRESH, F.EE_POS, F.GRIPPER, F.OBJECTS, F.ACTION, F.REWARD]
    cols = read_columns(root, [*keys, "episode_index"])
    sel = np.flatnonzero(cols["episode_index"] == episode)
    if len(sel) == 0:
        raise ValueError(f"dataset {root} has no episode {episode}")
    env = cols[F.OBJECTS][sel].reshape(len(sel), -1, 8)
    return log_episode(
        Path(path),
        f"episode_{episode}",
        sim_time_s=cols[F.SIM_TIME][sel, 0],
        fresh=cols[F.FRESH][sel, 0].astype(bool),
        depth_m=cols[F.DEPTH][sel],
        objects_world_m=[e[e[:, 7] > 0.5, :3] for e in env],
        hand_world_m=cols[F.EE_POS][sel],
        action=cols[F.ACTION][sel],
        gripper_closure=cols[F.GRIPPER][sel, 0],
        reward=cols[F.REWARD][sel, 0],
    )
