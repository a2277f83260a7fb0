"""Evaluation (``grasp-mars-eval``): grasp rounds of a policy in the cell; GSR, DR and MSR.

    grasp-mars-eval --policy.type=oracle --rounds=20 --seed=0 --output_dir=outputs/eval/oracle

Writes ``eval_info.json`` (``per_round``, ``aggregated``, the resolved ``config``, ``versions``)
and ``eval_table.md`` into ``output_dir``, which must not exist or be empty.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from tqdm import tqdm

from grasp_mars.cell import CellConfig, GraspCell
from grasp_mars.control.executor import ExecutorConfig
from grasp_mars.evaluation.metrics import aggregate
from grasp_mars.evaluation.replay import RoundReplay
from grasp_mars.evaluation.rollout import IntervalConfig, run_rounds
from grasp_mars.io import (
    UserError,
    config_to_dict,
    markdown_table,
    prepare_output_dir,
    versions,
    write_json,
)
from grasp_mars.policies.factory import PolicySpec, make_policy
from grasp_mars.sim.camera import CameraConfig
from grasp_mars.sim.scene import SceneConfig


@dataclass
class EvalConfig:
    """Evaluate a policy over grasp rounds."""

    policy: PolicySpec = field(default_factory=PolicySpec)
    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    rounds: int = 15
    """Number of rounds (the paper's 15; each with scene.num_objects objects from the test
    split and `interactions` observations, at most 30 s of sim time per object)."""
    interactions: int = 6
    """Interactions (observations) per round."""
    seed: int = 0
    """Evaluation seed; round i draws its scene and policy noise from (seed, i, eval stream),
    never the scenes a dataset with any seed was generated from."""
    interval: IntervalConfig = field(default_factory=IntervalConfig)
    output_dir: str | None = None
    """Folder for eval_info.json and eval_table.md; must not exist or be empty (default
    outputs/eval/POLICY_LAYOUT_seedSEED)."""
    rerun: bool = False
    """Write a Rerun replay of every round to output_dir/replays/round_NNN.rrd."""


def cell_config(cfg: EvalConfig) -> CellConfig:
    """The cell an evaluation config describes (also used by grasp-mars-replay)."""
    return CellConfig(
        scene=cfg.scene, camera=cfg.camera, executor=cfg.executor, interactions=cfg.interactions
    )


def evaluate(cfg: EvalConfig) -> dict:
    # every check comes before the output folder is made: bad input leaves nothing behind
    if cfg.rounds < 1:
        raise UserError(f"rounds must be >= 1, got {cfg.rounds}")
    if cfg.interactions < 1:  # else a round has no attempt and GSR reads 0.000 of nothing
        raise UserError(f"interactions must be >= 1, got {cfg.interactions}")
    cfg.scene.validate()
    cfg.camera.validate()
    cfg.interval.validate()
    policy = make_policy(cfg.policy)
    name = policy.name if cfg.policy.path else cfg.policy.type
    cell = GraspCell(cell_config(cfg))  # validates the object set before any folder is made
    out_dir = prepare_output_dir(
        cfg.output_dir or f"outputs/eval/{name}_{cfg.scene.layout}_seed{cfg.seed}"
    )
    t0 = time.perf_counter()
    results, per_round = [], []
    replays: dict[int, RoundReplay] = {}

    def observer_for(i: int) -> list[RoundReplay]:
        if not cfg.rerun:
            return []
        replays[i] = RoundReplay(
            cell, out_dir / "replays" / f"round_{i:03d}.rrd", f"{name}_round_{i}"
        )
        return [replays[i]]

    bar = tqdm(
        run_rounds(
            cell,
            policy,
            cfg.rounds,
            cfg.seed,
            cfg.interval,
            observer_for,
        ),
        total=cfg.rounds,
        unit="round",
        desc=f"eval {name}",
    )
    for result, wall_s in bar:
        results.append(result)
        row = result.to_dict() | {"wall_s": wall_s}
        if result.index in replays:
            replays.pop(result.index).close()
            row["replay"] = str(out_dir / "replays" / f"round_{result.index:03d}.rrd")
        per_round.append(row)
        agg = aggregate(results)
        bar.set_postfix(gsr=f"{agg['gsr']:.2f}", dr=f"{agg['dr']:.2f}")
    cell.close()
    aggregated = aggregate(results) | {"eval_s": time.perf_counter() - t0}
    info = {
        "per_round": per_round,
        "aggregated": aggregated,
        "config": config_to_dict(cfg),
        "versions": versions(),
    }
    write_json(out_dir / "eval_info.json", info)
    table = markdown_table(
        ["policy", "layout", "objects", "rounds", "GSR", "DR", "MSR", "attempts", "successes"],
        [
            [
                name,
                cfg.scene.layout,
                cfg.scene.objects,
                cfg.rounds,
                aggregated["gsr"],
                aggregated["dr"],
                aggregated["msr"],
                aggregated["attempts"],
                aggregated["successes"],
            ]
        ],
    )
    (out_dir / "eval_table.md").write_text(table)
    print(table)
    print(f"wrote {out_dir / 'eval_info.json'}")
    if cfg.rerun:
        print(f"replays: {out_dir / 'replays'} (rerun FILE.rrd)")
    return info
