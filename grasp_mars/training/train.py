"""``grasp-mars-train``: offline training of a grasp_mars model on an encoded dataset, through
the one loop of :mod:`grasp_mars.training.loop` (output folder, checkpoints and ``--resume``
are described there). The types it trains are the learned rows of the one policy table
(:data:`grasp_mars.policies.factory.POLICY_TYPES`); :func:`get_trainer_class` names each one's
trainer."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from grasp_mars.data.loading import DatasetSpec
from grasp_mars.io import UserError
from grasp_mars.policies.base import GraspMarsPolicyConfig
from grasp_mars.policies.factory import TD3BC_TYPES, TRAINABLE
from grasp_mars.training.loop import LoopConfig, run

DEFAULT_STEPS = {"mars": 2000, **{kind: 3000 for kind in TRAINABLE if kind != "mars"}}
"""Updates per policy type when --steps is not given: the one source of these defaults (demo,
reproduce and the README use them). TD3-BC 3,000: the interaction-level critics diverge later
on our datasets (results/REPORT.md); MARS 2,000: its held-out loss has levelled off by then."""


def get_trainer_class(kind: str) -> type:
    """The trainer of learned policy type ``kind`` (the interface of
    :mod:`grasp_mars.training.loop`), imported on first use."""
    if kind == "mars":
        from grasp_mars.training.mars import MarsTrainer

        return MarsTrainer
    if kind in TD3BC_TYPES:
        from grasp_mars.training.td3bc import TD3BCTrainer

        return TD3BCTrainer
    raise UserError(f"--policy.type={kind} is not a grasp_mars model; one of {list(TRAINABLE)}")


@dataclass
class TrainConfig(LoopConfig):
    """Train a grasp_mars model offline on a local LeRobot dataset."""

    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    policy: GraspMarsPolicyConfig | None = None
    """The model to train; pick it with --policy.type (mars, td3bc, dense_td3bc, frameskip_td3bc,
    multistep_td3bc, mars_td3bc)."""
    steps: int | None = None
    """Optimiser updates in all (a resumed run continues up to this number); default the
    policy type's own (mars 2000, the TD3-BC family 3000, DEFAULT_STEPS)."""
    batch_size: int = 128
    """Samples per update (the paper's 128)."""
    eval_every: int = 0
    """TD3-BC types, evaluate the policy in the cell every this many updates (0 = never); the
    log gets eval_gsr, eval_dr, eval_msr."""
    eval_rounds: int = 3
    """Rounds of each such evaluation (pile, 6 test objects, the evaluation seed stream)."""
    eval_seed: int = 0
    """Seed of those evaluation rounds."""


class _InTrainingEval:
    """A few evaluation rounds of the policy being trained (one cell, reused)."""

    def __init__(self, rounds: int, seed: int):
        from grasp_mars.cell import CellConfig, GraspCell

        self.cell = GraspCell(CellConfig())
        self.rounds, self.seed = rounds, seed

    def __call__(self, trainer) -> dict:
        from grasp_mars.policies.learned import LearnedPolicy
        from grasp_mars.rollout.loop import run_round
        from grasp_mars.rollout.metrics import aggregate

        model = trainer.policy
        was_training = model.training
        model.eval()
        policy = LearnedPolicy(model)
        results = [run_round(self.cell, policy, self.seed, i) for i in range(self.rounds)]
        model.train(was_training)
        agg = aggregate(results)
        return {"eval_gsr": agg["gsr"], "eval_dr": agg["dr"], "eval_msr": agg["msr"]}

    def close(self) -> None:
        self.cell.close()


def train(cfg: TrainConfig) -> dict:
    if cfg.policy is None:
        raise UserError(f"--policy.type is required ({', '.join(TRAINABLE)})")
    if not cfg.dataset.root:
        raise UserError("--dataset.root is required")
    if cfg.eval_every < 0 or cfg.eval_rounds < 1:
        raise UserError("--eval_every must be >= 0 and --eval_rounds >= 1")
    kind = cfg.policy.type
    if cfg.steps is None:
        cfg.steps = DEFAULT_STEPS.get(kind, 1)
    if cfg.eval_every and kind == "mars":
        raise UserError("--eval_every needs a policy; MARS is an action decoder (train mars_td3bc)")
    trainer_cls = get_trainer_class(kind)
    evaluator = _InTrainingEval(cfg.eval_rounds, cfg.eval_seed) if cfg.eval_every else None
    try:
        summary = run(
            cfg,
            lambda: trainer_cls(cfg.policy, cfg.dataset.root, cfg.batch_size, cfg.val_fraction),
            kind,
            free=("eval_every", "eval_rounds", "eval_seed"),
            evaluate=evaluator,
            eval_every=cfg.eval_every,
            summary_extra={
                "policy_type": kind,
                "dataset_root": str(Path(cfg.dataset.root).resolve()),
            },
        )
    finally:
        if evaluator is not None:
            evaluator.close()
    print(
        f"wrote {kind} to {Path(cfg.output_dir).resolve()} ({cfg.steps} steps, "
        f"{summary['steps_per_s']:.1f} steps/s; "
        f"final loss {summary['final'].get('loss', float('nan')):.4f})"
    )
    return summary
