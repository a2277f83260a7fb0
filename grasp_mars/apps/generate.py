"""Dataset generation (``grasp-mars-generate``): policy rounds as a LeRobot v3 dataset,
crash-safe and parallel.

    grasp-mars-generate --output_dir=datasets/random_pile --rounds=500 --policy.type=random \\
        --workers=2 --seed=0

Round ``i`` always draws its scene, policy noise and intervals from ``(seed, i)``, so the dataset
does not depend on ``--workers``. Every finished round is durable (see
:mod:`grasp_mars.data.writer`); ``--resume=true`` finishes a run that was interrupted and gives
the same dataset an uninterrupted run would. Load the result offline with
``LeRobotDataset(repo_id, root=output_dir)`` (``HF_HUB_OFFLINE=1``).
"""

from __future__ import annotations

import time
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from grasp_mars.cell import CellConfig
from grasp_mars.constants import INTERACTIONS_PER_ROUND
from grasp_mars.control.action_space import ActionConfig
from grasp_mars.control.executor import ExecutorConfig
from grasp_mars.data import features as F
from grasp_mars.data import writer
from grasp_mars.data.recorder import record_round
from grasp_mars.geometry import CameraConfig
from grasp_mars.io import (
    UserError,
    check_free_space,
    config_diff,
    config_to_dict,
    output_lock,
    read_json_dict,
    versions,
    write_json,
)
from grasp_mars.policies.factory import PolicySpec, make_policy
from grasp_mars.reward import RewardConfig
from grasp_mars.rollout.loop import IntervalConfig, fit_camera
from grasp_mars.rollout.runner import (
    RUNNER_FIELDS,
    RunnerConfig,
    output_probe,
    remove_stale_probes,
    run_rounds,
    runner_session,
    sees_output,
    worker_cell,
)
from grasp_mars.sim.scene import SceneConfig, load_object_set


# Defaults that differ from the shared configs are class defaults, not default_factory lambdas:
# draccus rebuilds a nested config from its class as soon as one of its fields is on the command
# line, so `--policy.random.pick=depth` would otherwise silently reset the type to oracle.
@dataclass
class GeneratePolicySpec(PolicySpec):
    """Which policy records the rounds. type: random (default) | oracle."""

    type: str = "random"
    """random | oracle."""


@dataclass
class GenerateSceneConfig(SceneConfig):
    """The scenes of the recorded rounds (training objects by default)."""

    objects: str = "train"
    """train | test | unseen (the held-out family, never to be recorded for training) | a folder
    or glob of URDFs."""


@dataclass
class GenerateConfig(RunnerConfig):
    """Record rounds of a policy in the cell as a LeRobot dataset (--workers, --backend,
    --ray.*: where the rounds run)."""

    output_dir: str | None = None
    """Dataset folder (required), e.g. datasets/random_pile. Must not exist unless --resume."""
    rounds: int = 8
    """Rounds (episodes) to record."""
    seed: int = 0
    """Generation seed; round i uses seeds derived from (seed, i)."""
    resume: bool = False
    """Finish an interrupted run in output_dir (its saved config must match this one)."""
    repo_id: str | None = None
    """LeRobot repo id recorded in the dataset (default grasp_mars/DIRNAME)."""
    interactions: int = INTERACTIONS_PER_ROUND
    """Interactions per round under the fixed protocol (intermittent rounds execute at most
    interval.waypoints waypoints, 1.5 x interactions x 16 by default)."""
    policy: GeneratePolicySpec = field(default_factory=GeneratePolicySpec)
    scene: GenerateSceneConfig = field(default_factory=GenerateSceneConfig)
    interval: IntervalConfig = field(default_factory=IntervalConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)


# fields that may differ between a run and its resume
RESUME_FREE_FIELDS = ("resume", "output_dir", *RUNNER_FIELDS)
"""Where and how a run runs is not part of it: a moved or copied folder resumes, on either
backend."""

_worker: dict = {}


def _init_worker(cfg: GenerateConfig, output_dir: str, probe: str | None = None):
    """A worker's cell and policy; it writes its rounds into ``output_dir`` if it sees it (see
    :func:`grasp_mars.rollout.runner.output_probe`), else hands them back to the driver."""
    _worker["cfg"] = cfg
    _worker["out"] = Path(output_dir)
    _worker["writes"] = sees_output(probe)
    _worker["cell"] = worker_cell(
        CellConfig(
            scene=cfg.scene,
            camera=cfg.camera,
            executor=cfg.executor,
            action=cfg.action,
            interactions=cfg.interactions,
        )
    )
    _worker["policy"] = make_policy(cfg.policy)
    fit_camera(_worker["policy"], cfg.camera)
    _worker["features"] = F.dataset_features(cfg.camera.height, cfg.camera.width)
    return _worker["cell"]


def _record(index: int) -> tuple[dict, list[dict] | None]:
    """Round ``index``: its summary, and its frames if this worker did not write them."""
    cfg = _worker["cfg"]
    t0 = time.perf_counter()
    timers = _worker["cell"].timers
    timers.reset()
    rec = record_round(
        _worker["cell"], _worker["policy"], cfg.seed, index, cfg.interval, cfg.reward
    )
    sim_wall = timers.snapshot()
    summary = rec.summary() | {
        "record_wall_s": time.perf_counter() - t0,
        "physics_s": sim_wall.get("physics", 0.0),
        "render_s": sim_wall.get("render", 0.0),
    }
    if not _worker["writes"]:
        return summary, rec.frames
    t1 = time.perf_counter()
    writer.write_round_shard(_worker["out"], index, rec.frames, _worker["features"], summary)
    summary["write_wall_s"] = time.perf_counter() - t1
    return summary, None


def validate(cfg: GenerateConfig) -> None:
    """Every check on the flags, before the output folder exists: a folder left by a run that
    failed here could not be resumed."""
    if not cfg.output_dir:
        raise UserError("--output_dir is required (e.g. --output_dir=datasets/random_pile)")
    if cfg.rounds < 1:
        raise UserError(f"rounds must be >= 1, got {cfg.rounds}")
    cfg.validate_runner()
    if cfg.interactions < 1:
        raise UserError(f"interactions must be >= 1, got {cfg.interactions}")
    cfg.scene.validate()
    cfg.camera.validate()
    cfg.interval.validate()
    cfg.executor.validate()
    fit_camera(make_policy(cfg.policy), cfg.camera)
    load_object_set(cfg.scene.objects, cfg.scene.object_scale)  # parses every URDF


def generate(cfg: GenerateConfig) -> dict:
    validate(cfg)
    out = Path(cfg.output_dir).expanduser().resolve()
    if out.exists() and cfg.resume:
        saved_path = out / writer.CONFIG_FILE
        if not saved_path.exists():
            raise UserError(f"{out} is not a grasp-mars-generate run (no {writer.CONFIG_FILE})")
        saved = read_json_dict(saved_path, "generation config").get("config")
        if not isinstance(saved, dict):
            raise UserError(f"{saved_path} has no 'config'")
        # a moved or renamed run keeps the repo id it was started with
        cfg.repo_id = cfg.repo_id or saved.get("repo_id")
    cfg.repo_id = cfg.repo_id or f"grasp_mars/{out.name}"
    cfg_dict = config_to_dict(cfg)
    if out.exists():
        if not cfg.resume:
            raise UserError(
                f"output_dir {out} already exists; pass --resume=true to finish an "
                "interrupted run, or choose another folder"
            )
        diff = config_diff(saved, cfg_dict, RESUME_FREE_FIELDS)
        if diff:
            raise UserError(
                f"--resume with a different config than the run in {out} "
                f"(differs in: {', '.join(diff)})"
            )
        if writer.is_complete(out):
            print(f"{out} is already complete ({cfg.rounds} rounds); nothing to do")
            return read_json_dict(saved_path)
    # every check is done; a Ray cluster that cannot be reached fails here, before the folder
    # is made or touched
    _check_free_space(out, cfg.rounds)
    with runner_session(cfg):
        return _record_rounds(cfg, out, cfg_dict)


MIN_BYTES_PER_ROUND = 100_000
"""A lower bound of a recorded round's size on disk (about 0.3 MB measured at the default
camera, generate_stats.json's bytes_per_round), for the free-space check before a run."""


def _check_free_space(out: Path, rounds: int) -> None:
    """Refuse, before anything is made, a run whose rounds cannot fit on the disk."""
    need = rounds * MIN_BYTES_PER_ROUND * 2  # the round shards, then the merged copy
    check_free_space(out, need, f"{rounds} rounds", "record fewer rounds or free space")


def _record_rounds(cfg: GenerateConfig, out: Path, cfg_dict: dict) -> dict:
    """Record the rounds ``out`` lacks (a new run, or a resume past its checks) and merge,
    holding the folder's lock: a second run (or resume) of the same folder is refused before
    it removes or writes anything."""
    if not out.exists():
        out.mkdir(parents=True)
    with output_lock(out):
        if (out / writer.CONFIG_FILE).exists():
            remove_stale_probes(out)
            dropped = writer.remove_unfinished(out)
            if dropped:
                print(f"removed {len(dropped)} unfinished round(s): {', '.join(dropped)}")
        else:
            (out / writer.ROUNDS_DIR).mkdir()
            write_json(out / writer.CONFIG_FILE, {"config": cfg_dict, "versions": versions()})
        return _record_locked(cfg, out)


def _record_locked(cfg: GenerateConfig, out: Path) -> dict:

    done = writer.finished_rounds(out)
    todo = [i for i in range(cfg.rounds) if i not in done]
    summaries = dict(done)
    bar = tqdm(total=cfg.rounds, initial=len(done), unit="round", desc="generate")
    successes = sum(s["successes"] for s in done.values())
    t0 = time.perf_counter()
    features = F.dataset_features(cfg.camera.height, cfg.camera.width)

    def on_done(result: tuple[dict, list[dict] | None]) -> None:
        nonlocal successes
        summary, frames = result
        if frames is not None:  # a worker that does not see output_dir sent the round back
            t1 = time.perf_counter()
            writer.write_round_shard(out, summary["index"], frames, features, summary)
            summary["write_wall_s"] = time.perf_counter() - t1
        summary["done_at_s"] = time.perf_counter() - t0
        summaries[summary["index"]] = summary
        successes += summary["successes"]
        bar.set_postfix(successes=successes)
        bar.update(1)

    with bar:  # closed before an error is printed
        if cfg.backend == "local" and (cfg.workers == 1 or len(todo) <= 1):
            _init_worker(cfg, str(out))
            for i in todo:
                on_done(_record(i))
        elif todo:
            with output_probe(out, cfg) as probe:
                rounds = run_rounds(
                    todo,
                    cfg,
                    init=_init_worker,
                    init_args=(cfg, str(out), probe),
                    task=_record,
                    ordered=False,  # shards are merged in round order anyway
                    lost_hint="finished rounds are kept; --resume=true records the rest",
                )
                with closing(rounds):  # its workers stop even if a round fails
                    for result in rounds:
                        on_done(result)
    gen_wall = time.perf_counter() - t0
    writer.merge_rounds(out, cfg.repo_id, cfg.rounds)
    rows = [summaries[i] for i in range(cfg.rounds)]
    attempts = sum(r["attempts"] for r in rows)
    stats = {
        "rounds": cfg.rounds,
        "frames": sum(r["frames"] for r in rows),
        "attempts": attempts,
        "successes": sum(r["successes"] for r in rows),
        "gsr": sum(r["successes"] for r in rows) / attempts if attempts else 0.0,
        "removed": sum(r["removed"] for r in rows),
        "objects": sum(r["objects"] for r in rows),
        "wall_s_this_run": gen_wall,
        "bytes": sum(f.stat().st_size for f in out.rglob("*") if f.is_file()),
    }
    stats["bytes_per_round"] = stats["bytes"] / cfg.rounds
    write_json(out / "generate_stats.json", {"stats": stats, "per_round": rows})
    print(
        f"wrote {cfg.rounds} rounds ({stats['frames']} frames, "
        f"{stats['bytes_per_round'] / 1e6:.2f} MB/round) to {out}; {cfg.policy.type} policy "
        f"grasp success {stats['successes']}/{attempts}"
    )
    return stats
