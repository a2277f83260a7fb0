"""The offline training loop behind ``grasp-mars-train``, shared by every ``--policy.type``.

A trainer (one per policy type, see ``TRAINERS``) owns the data, the model and its optimisers
and does one update per :meth:`step`; this loop adds what LeRobot's ``lerobot-train`` adds:
seeding, tqdm, a JSONL log, periodic checkpoints, resume and a loss plot.

Output folder::

    OUT/config.json, OUT/model.safetensors     the final pretrained folder (from_pretrained)
    OUT/train_config.json                      the resolved command config
    OUT/train_log.jsonl, OUT/loss.png          training log and plot
    OUT/checkpoints/NNNNNN/pretrained_model/   periodic checkpoints, with
    OUT/checkpoints/NNNNNN/training_state.pt   optimiser and RNG states, for --resume
    OUT/checkpoints/last                       the newest checkpoint's step, as text
"""

from __future__ import annotations

import importlib
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import draccus
import numpy as np
import torch
from safetensors.torch import load_file
from tqdm import tqdm

from grasp_mars.cli.common import DatasetSpec, UserError, prepare_output_dir, versions, write_json
from grasp_mars.policies.base import GraspMarsPolicyConfig

TRAINERS = {
    "mars": "grasp_mars.policies.mars.training:MarsTrainer",
    **{
        kind: "grasp_mars.policies.td3bc.training:TD3BCTrainer"
        for kind in ("td3bc", "dense_td3bc", "frameskip_td3bc", "multistep_td3bc", "mars_td3bc")
    },
}
"""policy type -> ``module:Trainer``, imported on demand."""


@dataclass
class TrainConfig:
    """Train a grasp_mars model offline on a local LeRobot dataset."""

    dataset: DatasetSpec = field(default_factory=DatasetSpec)
    policy: GraspMarsPolicyConfig | None = None
    """The model to train; pick it with --policy.type (mars, td3bc, dense_td3bc, frameskip_td3bc,
    multistep_td3bc, mars_td3bc)."""
    output_dir: str | None = None
    """Folder to create (must not exist or be empty, unless --resume=true)."""
    steps: int = 5000
    """Optimiser updates in all (a resumed run continues up to this number)."""
    batch_size: int = 128
    """Samples per update (the paper's 128)."""
    val_fraction: float = 0.1
    """Share of episodes (the last ones) held out for validation."""
    seed: int = 0
    """Seed of initialisation, batch order and sampling noise."""
    log_every: int = 100
    """Updates between log lines."""
    save_every: int = 1000
    """Updates between checkpoints (0 = only the final one)."""
    resume: bool = False
    """Continue the run in output_dir from its last checkpoint (same flags)."""
    eval_every: int = 0
    """TD3-BC types, evaluate the policy in the cell every this many updates (0 = never); the
    log gets eval_gsr, eval_dr, eval_msr."""
    eval_rounds: int = 3
    """Rounds of each such evaluation (pile, 6 test objects, the evaluation seed stream)."""
    eval_seed: int = 0
    """Seed of those evaluation rounds."""


def _trainer_class(kind: str):
    if kind not in TRAINERS:
        raise UserError(
            f"--policy.type={kind} cannot be trained here; choose one of {list(TRAINERS)}"
        )
    mod, cls = TRAINERS[kind].split(":")
    return getattr(importlib.import_module(mod), cls)


def _ckpt_dir(out: Path, step: int) -> Path:
    return out / "checkpoints" / f"{step:06d}"


def _save_checkpoint(out: Path, step: int, trainer, rng: np.random.Generator) -> None:
    final = _ckpt_dir(out, step)
    tmp = final.with_name(final.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    trainer.policy.save_pretrained(tmp / "pretrained_model")
    torch.save(
        {
            "step": step,
            "trainer": trainer.state_dict(),
            "numpy_rng": rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
        },
        tmp / "training_state.pt",
    )
    if final.exists():
        shutil.rmtree(final)
    tmp.rename(final)
    (out / "checkpoints" / "last").write_text(f"{step}\n")


class _InTrainingEval:
    """A few evaluation rounds of the policy being trained (one cell, reused)."""

    def __init__(self, rounds: int, seed: int):
        from grasp_mars.cell import CellConfig, GraspCell

        self.cell = GraspCell(CellConfig())
        self.rounds, self.seed = rounds, seed

    def __call__(self, model) -> dict:
        from grasp_mars.evaluation.metrics import aggregate
        from grasp_mars.evaluation.rollout import run_rounds
        from grasp_mars.policies.learned import LearnedPolicy

        was_training = model.training
        model.eval()
        policy = LearnedPolicy(model=model)
        results = [r for r, _ in run_rounds(self.cell, policy, self.rounds, self.seed)]
        model.train(was_training)
        agg = aggregate(results)
        return {"eval_gsr": agg["gsr"], "eval_dr": agg["dr"], "eval_msr": agg["msr"]}

    def close(self) -> None:
        self.cell.close()


def _comparable(cfg_dict: dict) -> dict:
    d = dict(cfg_dict)
    for k in (
        "resume",
        "steps",
        "log_every",
        "save_every",
        "eval_every",
        "eval_rounds",
        "eval_seed",
    ):
        d.pop(k, None)
    return d


def train(cfg: TrainConfig) -> dict:
    if cfg.policy is None:
        raise UserError(f"--policy.type is required ({', '.join(TRAINERS)})")
    if not cfg.dataset.root:
        raise UserError("--dataset.root is required")
    if not cfg.output_dir:
        raise UserError("--output_dir is required")
    if cfg.steps < 1 or cfg.batch_size < 1 or cfg.log_every < 1 or cfg.save_every < 0:
        raise UserError("steps, batch_size and log_every must be >= 1, save_every >= 0")
    if not 0 <= cfg.val_fraction < 1:
        raise UserError("--val_fraction must be in [0, 1)")
    if cfg.eval_every < 0 or cfg.eval_rounds < 1:
        raise UserError("--eval_every must be >= 0 and --eval_rounds >= 1")
    kind = cfg.policy.type
    if cfg.eval_every and kind == "mars":
        raise UserError("--eval_every needs a policy; MARS is an action decoder (train mars_td3bc)")
    trainer_cls = _trainer_class(kind)
    out = Path(cfg.output_dir).expanduser().resolve()
    cfg_dict = json.loads(json.dumps(draccus.encode(cfg), default=str))
    start_step = 0
    state = None
    if cfg.resume:
        last = out / "checkpoints" / "last"
        if not last.is_file():
            raise UserError(f"--resume=true but {out} has no checkpoint to resume from")
        saved = json.loads((out / "train_config.json").read_text())
        if _comparable(saved) != _comparable(cfg_dict):
            raise UserError(
                f"--resume=true with flags that differ from the run in {out} "
                "(only steps, log_every and save_every may change)"
            )
        start_step = int(last.read_text())
        if start_step >= cfg.steps and (out / "model.safetensors").is_file():
            raise UserError(f"{out} already finished {start_step} >= {cfg.steps} steps")
        state = torch.load(_ckpt_dir(out, start_step) / "training_state.pt", weights_only=False)
    elif out.exists() and (not out.is_dir() or any(out.iterdir())):
        prepare_output_dir(out)  # raises the usual refusal

    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    trainer = trainer_cls(cfg.policy, cfg.dataset.root, cfg.batch_size, cfg.val_fraction)
    if state is None:
        out = prepare_output_dir(out)  # only once the data loaded: bad input leaves nothing
    if state is not None:
        weights = _ckpt_dir(out, start_step) / "pretrained_model" / "model.safetensors"
        trainer.policy.load_state_dict(load_file(str(weights)), strict=True)
        trainer.load_state_dict(state["trainer"])
        rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
    else:
        write_json(out / "train_config.json", cfg_dict)

    log_path = out / "train_log.jsonl"
    history = []
    if log_path.exists():
        history = [json.loads(x) for x in log_path.read_text().splitlines() if x.strip()]
        history = [h for h in history if h["step"] <= start_step]
    t0 = time.perf_counter()
    wall0 = history[-1]["wall_s"] if history else 0.0
    bar = tqdm(
        range(start_step + 1, cfg.steps + 1),
        desc=f"train {kind}",
        unit="step",
        mininterval=1.0,
        initial=start_step,
        total=cfg.steps,
    )
    evaluator = _InTrainingEval(cfg.eval_rounds, cfg.eval_seed) if cfg.eval_every else None
    with log_path.open("w") as log:
        for h in history:
            log.write(json.dumps(h) + "\n")
        for step in bar:
            eval_now = evaluator is not None and step % cfg.eval_every == 0
            log_now = step % cfg.log_every == 0 or step == cfg.steps or eval_now
            info = trainer.step(rng, want_info=log_now)
            if log_now:
                row = {"step": step, **info, **trainer.validate()}
                if eval_now:
                    row |= evaluator(trainer.policy)
                row["wall_s"] = wall0 + time.perf_counter() - t0
                history.append(row)
                log.write(json.dumps(row) + "\n")
                log.flush()
                bar.set_postfix(loss=f"{info.get('loss', float('nan')):.4f}")
            if cfg.save_every and step % cfg.save_every == 0 and step != cfg.steps:
                _save_checkpoint(out, step, trainer, rng)
    if evaluator is not None:
        evaluator.close()
    _save_checkpoint(out, cfg.steps, trainer, rng)
    final = trainer.finalize()
    trainer.policy.save_pretrained(out)
    steps_run = cfg.steps - start_step
    elapsed = time.perf_counter() - t0
    summary = {
        "policy_type": kind,
        "steps": cfg.steps,
        "steps_per_s": steps_run / elapsed if elapsed > 0 else None,
        "final": history[-1] if history else {},
        "finalize": final,
        **trainer.counts(),
        "dataset_root": str(Path(cfg.dataset.root).resolve()),
        "versions": versions(),
    }
    write_json(out / "train_summary.json", summary)
    plot_history(history, out / "loss.png", f"{kind} training")
    print(
        f"wrote {kind} to {out} ({cfg.steps} steps, {summary['steps_per_s']:.1f} steps/s; "
        f"final loss {summary['final'].get('loss', float('nan')):.4f})"
    )
    return summary


def plot_history(history: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        return
    keys = [
        k
        for k in history[0]
        if k not in ("step", "wall_s")
        and not k.startswith("eval_")
        and isinstance(history[0][k], float)
    ]
    evals = [h for h in history if "eval_gsr" in h]
    if evals:
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4))
        for k in ("eval_gsr", "eval_dr", "eval_msr"):
            ax2.plot(
                [h["step"] for h in evals], [h[k] for h in evals], marker="o", label=k[5:].upper()
            )
        ax2.set_ylim(0, 1.05)
        ax2.set_xlabel("step")
        ax2.set_title("evaluation rounds during training")
        ax2.legend(fontsize=7)
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
    steps = [h["step"] for h in history]
    for k in keys:
        vals = np.array([h.get(k, np.nan) for h in history], dtype=float)
        if np.all(vals > 0):
            ax.plot(steps, vals, label=k, linestyle="--" if k.startswith("val_") else "-")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
