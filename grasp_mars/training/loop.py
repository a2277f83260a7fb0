"""The one offline training loop, behind ``grasp-mars-train`` and ``grasp-mars-train-encoder``.

A :class:`Trainer` (one per model: the depth encoder, MARS, the TD3-BC family) owns the data,
the model and its optimisers and does one update per :meth:`Trainer.step`. This loop adds what
LeRobot's ``lerobot-train`` adds: seeding, tqdm, a JSONL log, periodic checkpoints, resume, a
loss plot, and it refuses to write a model that is not finite.

Output folder::

    OUT/config.json, OUT/model.safetensors     the final pretrained folder (from_pretrained)
    OUT/train_config.json                      the resolved command config
    OUT/train_log.jsonl, OUT/loss.png          training log (strict JSON) and plot
    OUT/train_summary.json                     written last: the run is complete
    OUT/checkpoints/NNNNNN/pretrained_model/   periodic checkpoints, with
    OUT/checkpoints/NNNNNN/training_state.pt   weights, optimiser and RNG states, for --resume
    OUT/checkpoints/last                       the newest checkpoint's step, as text

``training_state.pt`` holds tensors, numbers and strings only and is loaded with
``torch.load(weights_only=True)``: a crafted checkpoint cannot run code on ``--resume``.
The folder's location is not part of a run's identity: a run copied or moved elsewhere resumes.
"""

from __future__ import annotations

import json
import pickle
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import draccus
import numpy as np
import torch
from tqdm import tqdm

from grasp_mars.io import (
    UserError,
    check_free_space,
    config_diff,
    finite_json,
    first_line,
    non_finite,
    read_json_dict,
    refuse_existing,
    versions,
    write_json,
)

TRAINING_STATE = "training_state.pt"
SUMMARY_FILE = "train_summary.json"
CONFIG_FILE = "train_config.json"


class Trainer(Protocol):
    """What the loop needs of a model's trainer."""

    def step(self, rng: np.random.Generator, want_info: bool) -> dict:
        """One update with a batch drawn from ``rng``; its losses when ``want_info``."""

    def validate(self) -> dict:
        """Held-out losses (``val_*``), or ``{}``."""

    def save_pretrained(self, path: Path, summary: dict | None = None) -> None:
        """Write the pretrained folder (``summary`` is the finished run's, else None)."""

    def state_dict(self) -> dict:
        """Everything a resume needs: weights, optimiser states (tensors and numbers only)."""

    def load_state_dict(self, state: dict) -> None: ...

    def finalize(self) -> dict:
        """Work after the last update (e.g. MARS's latent bounds); returns what to record."""

    def counts(self) -> dict:
        """Sizes of the training and validation sets, for the summary."""


@dataclass
class LoopConfig:
    """Fields every training command shares (subclasses add the model and set defaults)."""

    output_dir: str | None = None
    """Folder to create (must not exist or be empty, unless --resume=true)."""
    steps: int = 5000
    """Optimiser updates in all (a resumed run continues up to this number)."""
    batch_size: int = 128
    """Samples per update."""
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

    def validate_loop(self) -> None:
        if not self.output_dir:
            raise UserError("--output_dir is required")
        if self.steps < 1 or self.batch_size < 1 or self.log_every < 1 or self.save_every < 0:
            raise UserError("steps, batch_size and log_every must be >= 1, save_every >= 0")
        if not 0 <= self.val_fraction < 1:
            raise UserError("--val_fraction must be in [0, 1)")


RESUME_FREE = ("output_dir", "resume", "steps", "log_every", "save_every")
"""Fields a resume may change: where the run lives and how long, how often, it logs and saves."""


def ckpt_dir(out: Path, step: int) -> Path:
    return out / "checkpoints" / f"{step:06d}"


def _tensors(obj, key=None):
    """``(key, tensor)`` of every tensor in a nested state dict (optimiser states included)."""
    if isinstance(obj, torch.Tensor):
        yield key, obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _tensors(v, k)
    elif isinstance(obj, list | tuple):
        for v in obj:
            yield from _tensors(v, key)


def check_finite(state: dict, what: str) -> None:
    """UserError naming the first non-finite tensor of a (nested) state dict."""
    for k, v in _tensors(state):
        if v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise UserError(f"{what}: tensor {k} is not finite; nothing was written")


def save_checkpoint(out: Path, step: int, trainer: Trainer, rng: np.random.Generator) -> None:
    state = trainer.state_dict()
    check_finite(state, f"the model at step {step}")
    final = ckpt_dir(out, step)
    tmp = final.with_name(final.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    trainer.save_pretrained(tmp / "pretrained_model")
    torch.save(
        {
            "step": step,
            "trainer": state,
            "numpy_rng": rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
        },
        tmp / TRAINING_STATE,
    )
    if final.exists():
        shutil.rmtree(final)
    tmp.rename(final)
    (out / "checkpoints" / "last").write_text(f"{step}\n")


def last_checkpoint(out: Path) -> tuple[int, Path]:
    """The step in ``checkpoints/last`` and its training state file (UserError if unusable)."""
    last = out / "checkpoints" / "last"
    if not last.is_file():
        raise UserError(f"--resume=true but {out} has no checkpoint to resume from")
    text = last.read_text(errors="replace").strip()
    if not text.isdigit():
        raise UserError(f"{last} should hold a step number, it holds {text[:40]!r}")
    step = int(text)
    path = ckpt_dir(out, step) / TRAINING_STATE
    if not path.is_file():
        raise UserError(f"{last} names step {step}, but {path} does not exist")
    return step, path


def load_training_state(path: Path) -> dict:
    """A checkpoint's state, with ``weights_only=True``: refuses pickled code and junk."""
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as e:
        raise UserError(f"{path} is refused: more than weights ({first_line(e)})") from None
    except (RuntimeError, EOFError, OSError, ValueError) as e:
        raise UserError(f"{path} cannot be read ({first_line(e)})") from None
    if not isinstance(state, dict) or not {"step", "trainer", "numpy_rng", "torch_rng"} <= set(
        state
    ):
        raise UserError(f"{path} is not a grasp_mars training state")
    return state


def _resume_point(cfg: LoopConfig, out: Path, cfg_dict: dict, free: tuple[str, ...]):
    """(step, training state, its path) to resume from: (0, None, None) for a fresh run, whose
    folder must not hold another run."""
    if not cfg.resume:
        refuse_existing(out)
        return 0, None, None
    saved = read_json_dict(out / CONFIG_FILE, "training config")
    diff = config_diff(saved, cfg_dict, free)
    if diff:
        raise UserError(
            f"--resume=true with flags that differ from the run in {out}: {', '.join(diff)} "
            f"(only {', '.join(RESUME_FREE[2:])} may change)"
        )
    start_step, state_path = last_checkpoint(out)
    if start_step >= cfg.steps and (out / SUMMARY_FILE).is_file():
        raise UserError(f"{out} already finished {start_step} >= {cfg.steps} steps")
    state = load_training_state(state_path)
    if state["step"] != start_step:
        raise UserError(f"{state_path} holds step {state['step']}, not {start_step}")
    return start_step, state, state_path


def _read_history(log_path: Path, start_step: int) -> list[dict]:
    """The log's rows up to ``start_step`` (a resumed run rewrites the rest)."""
    history = []
    if log_path.exists():
        for n, line in enumerate(log_path.read_text().splitlines()):
            if not line.strip():
                continue
            try:
                history.append(json.loads(line))
            except json.JSONDecodeError:
                raise UserError(f"{log_path} line {n + 1} is not JSON") from None
    return [h for h in history if h.get("step", 0) <= start_step]


def _restore(trainer: Trainer, rng: np.random.Generator, state: dict, path: Path) -> None:
    """The trainer's weights and optimisers and both random generators, from a checkpoint."""
    try:
        trainer.load_state_dict(state["trainer"])
        rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
    except (KeyError, RuntimeError, TypeError, ValueError) as e:
        raise UserError(f"{path} does not fit this model ({first_line(e)})") from None


def _diverged(out: Path, row: dict, bad: str, step: int) -> UserError:
    last = out / "checkpoints" / "last"
    kept = int(last.read_text()) if last.is_file() else None
    return UserError(
        f"training diverged: {bad} is {row[bad]} at step {step}; stopped, "
        + (f"the checkpoint of step {kept} is kept" if kept else "no model written")
    )


def run(
    cfg: LoopConfig,
    make_trainer: Callable[[], Trainer],
    name: str,
    free: tuple[str, ...] = (),
    evaluate: Callable[[Trainer], dict] | None = None,
    eval_every: int = 0,
    summary_extra: dict | None = None,
) -> dict:
    """Train ``make_trainer()`` for ``cfg.steps`` updates into ``cfg.output_dir``; returns the
    summary (with ``summary_extra``). ``free``: further config fields a resume may change;
    ``evaluate(trainer)`` adds its numbers to every ``eval_every``-th log line."""
    cfg.validate_loop()
    out = Path(cfg.output_dir).expanduser().resolve()
    cfg_dict = json.loads(json.dumps(draccus.encode(cfg), default=str))
    start_step, state, state_path = _resume_point(cfg, out, cfg_dict, RESUME_FREE + tuple(free))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    trainer = make_trainer()  # loads and checks the data: bad input leaves nothing behind
    size = sum(t.numel() * t.element_size() for _, t in _tensors(trainer.state_dict()))
    # two checkpoints (the last and the one before it is replaced) and the final model
    check_free_space(out, 3 * size + 1_000_000, "the checkpoints", "free space")
    if state is None:
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / CONFIG_FILE, cfg_dict)
    else:
        _restore(trainer, rng, state, state_path)

    log_path = out / "train_log.jsonl"
    history = _read_history(log_path, start_step)
    t0 = time.perf_counter()
    wall0 = history[-1]["wall_s"] if history else 0.0
    bar = tqdm(
        range(start_step + 1, cfg.steps + 1),
        desc=f"train {name}",
        unit="step",
        mininterval=1.0,
        initial=start_step,
        total=cfg.steps,
    )
    with log_path.open("w") as log:
        for h in history:
            log.write(finite_json(h) + "\n")
        for step in bar:
            eval_now = evaluate is not None and step % eval_every == 0
            log_now = step % cfg.log_every == 0 or step == cfg.steps or eval_now
            info = trainer.step(rng, want_info=log_now)
            if log_now:
                row = {"step": step, **info, **trainer.validate()}
                bad = non_finite(row)
                if bad is not None:
                    raise _diverged(out, row, bad, step)
                if eval_now:
                    row |= evaluate(trainer)
                row["wall_s"] = wall0 + time.perf_counter() - t0
                history.append(row)
                log.write(finite_json(row) + "\n")
                log.flush()
                bar.set_postfix(loss=f"{info.get('loss', float('nan')):.4f}")
            if cfg.save_every and step % cfg.save_every == 0 and step != cfg.steps:
                save_checkpoint(out, step, trainer, rng)
    save_checkpoint(out, cfg.steps, trainer, rng)
    final = trainer.finalize()
    check_finite(trainer.state_dict(), f"the final model of {out}")
    elapsed = time.perf_counter() - t0
    summary = {
        "name": name,
        "steps": cfg.steps,
        "steps_per_s": (cfg.steps - start_step) / elapsed if elapsed > 0 else None,
        "final": history[-1] if history else {},
        "finalize": final,
        **trainer.counts(),
        **(summary_extra or {}),
        "config": cfg_dict,
        "versions": versions(),
    }
    trainer.save_pretrained(out, summary)
    plot_history(history, out / "loss.png", f"{name} training")
    write_json(out / SUMMARY_FILE, summary)
    return summary


def plot_history(history: list[dict], path: Path, title: str) -> None:
    """Every positive float series of the log on a log scale (``val_*`` dashed), and the
    evaluation rounds' GSR, DR and MSR beside it when the log has them."""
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
