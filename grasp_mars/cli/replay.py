"""``grasp-mars-replay``: a Rerun ``.rrd`` of one evaluated round or one dataset episode.

    grasp-mars-replay --eval_dir=outputs/eval/X --round=3 --output=round3.rrd
    grasp-mars-replay --dataset.root=datasets/random_pile --episode=0 --output=ep0.rrd

An evaluated round is simulated again from its ``eval_info.json`` (evaluation is deterministic:
the same config and seed give the same round), with the replay observer attached. Open the file
with ``rerun FILE.rrd``; the entities are listed in :mod:`grasp_mars.evaluation.replay`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import draccus

from grasp_mars.cli.common import run_cli
from grasp_mars.data.loading import DatasetSpec
from grasp_mars.io import UserError, read_json_dict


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
        from grasp_mars.evaluation.replay import episode_replay

        path = episode_replay(cfg.dataset.root, cfg.episode, out)
        print(f"wrote {path}")
        return path
    from grasp_mars.cell import GraspCell
    from grasp_mars.cli.eval import EvalConfig, cell_config
    from grasp_mars.evaluation.replay import RoundReplay
    from grasp_mars.evaluation.rollout import run_round
    from grasp_mars.policies.factory import make_policy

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


def main(argv: list[str] | None = None) -> int:
    return run_cli(ReplayConfig, replay, "grasp-mars-replay", argv)


if __name__ == "__main__":
    raise SystemExit(main())
