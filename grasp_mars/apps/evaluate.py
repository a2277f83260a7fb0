"""Evaluation (``grasp-mars-eval``): grasp rounds of a policy in the cell; GSR, DR and MSR.

    grasp-mars-eval --policy.type=oracle --rounds=20 --seed=0 --output_dir=outputs/eval/oracle

Writes ``eval_info.json`` (``policy``: the type and folder evaluated, ``per_round``,
``aggregated``, the resolved ``config``, ``versions``)
and ``eval_table.md`` into ``output_dir``, which must not exist or be empty.

``--workers=N`` runs rounds in N forked processes (or N Ray workers with ``--backend=ray``),
each with its own simulator and policy and torch on one thread; round ``i`` draws everything
from ``(seed, i)``, so the metrics depend neither on N nor on the backend (tested, for the
scripted and the shipped learned policy).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from grasp_mars.cell import CellConfig, GraspCell
from grasp_mars.constants import INTERACTIONS_PER_ROUND
from grasp_mars.control.action_space import ActionConfig
from grasp_mars.control.executor import ExecutorConfig
from grasp_mars.geometry import CameraConfig
from grasp_mars.io import (
    UserError,
    check_free_space,
    config_to_dict,
    markdown_table,
    output_lock,
    prepare_output_dir,
    refuse_existing,
    versions,
    write_json,
)
from grasp_mars.policies.factory import PolicySpec, make_policy
from grasp_mars.rollout.loop import IntervalConfig, Policy, fit_camera, run_round
from grasp_mars.rollout.metrics import RoundResult, aggregate
from grasp_mars.rollout.replay import RoundReplay
from grasp_mars.rollout.runner import (
    RunnerConfig,
    output_probe,
    run_rounds,
    runner_session,
    sees_output,
    worker_cell,
)
from grasp_mars.sim.scene import SceneConfig


@dataclass
class EvalConfig(RunnerConfig):
    """Evaluate a policy over grasp rounds (--workers, --backend, --ray.*: where they run)."""

    policy: PolicySpec = field(default_factory=PolicySpec)
    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    rounds: int = 15
    """Number of rounds (the paper's 15; each with scene.num_objects objects from the test
    split and `interactions` observations, at most 30 s of sim time per object)."""
    interactions: int = INTERACTIONS_PER_ROUND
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
        scene=cfg.scene,
        camera=cfg.camera,
        executor=cfg.executor,
        action=cfg.action,
        interactions=cfg.interactions,
    )


def _play(cell: GraspCell, policy, cfg: EvalConfig, name: str, out_dir: Path, i: int):
    """Round ``i``: ``(result, wall_s, replay path or None)``."""
    t0 = time.perf_counter()
    replay = None
    if cfg.rerun:
        path = out_dir / "replays" / f"round_{i:03d}.rrd"
        replay = RoundReplay(cell, path, f"{name}_round_{i}")
    result = run_round(cell, policy, cfg.seed, i, cfg.interval, [replay] if replay else ())
    if replay is not None:
        replay.close()
    return result, time.perf_counter() - t0, str(replay.path) if replay else None


REPLAY_BYTES_PER_ROUND = 2_000_000
"""An upper bound of one round's Rerun replay (0.8-0.9 MB measured at the default camera)."""
RESULT_BYTES = 1_000_000
"""eval_info.json and eval_table.md, with room to spare."""

_worker: dict = {}


def _init_worker(
    cfg: EvalConfig, name: str, out_dir: str, probe: str | None = None, policy: Policy | None = None
):
    """A worker's cell and policy (its own, or a copy of the ``policy`` the caller gave); it
    writes replays into ``out_dir`` if it sees it (see
    :func:`grasp_mars.rollout.runner.output_probe`), else sends them back to the driver as bytes."""
    cell = worker_cell(cell_config(cfg))
    policy = make_policy(cfg.policy) if policy is None else policy
    fit_camera(policy, cfg.camera)
    _worker.update(
        cell=cell,
        policy=policy,
        cfg=cfg,
        name=name,
        out=Path(out_dir),
        writes=sees_output(probe),
    )
    return cell


def _worker_round(i: int) -> tuple[RoundResult, float, str | bytes | None]:
    """Round ``i``: result, wall time, and the replay's path (or its bytes, for the driver to
    write, when this worker does not see the output folder)."""
    w = _worker
    if w["writes"] or not w["cfg"].rerun:
        return _play(w["cell"], w["policy"], w["cfg"], w["name"], w["out"], i)
    with tempfile.TemporaryDirectory() as tmp:
        result, wall_s, replay = _play(w["cell"], w["policy"], w["cfg"], w["name"], Path(tmp), i)
        return result, wall_s, Path(replay).read_bytes()


def evaluate(cfg: EvalConfig, policy: Policy | None = None) -> dict:
    """Evaluate ``cfg.policy``, or ``policy``: any object with the round loop's
    :class:`~grasp_mars.rollout.loop.Policy` interface (as vgn's clutter removal takes any
    planner; workers get copies of it). Returns what ``eval_info.json`` holds.

    The output folder is locked for the run (a second run into it is refused) and removed if
    the run stops before ``eval_info.json`` is written (Ctrl-C, a failed round), so nothing of
    it blocks a rerun."""
    given = policy
    policy = _checked(cfg, policy)  # every check comes before the output folder is made
    name = policy.name if cfg.policy.path or given is not None else cfg.policy.type
    if cfg.policy.path or given is not None:
        cfg.policy.type = name  # the record says what was evaluated, not the default type
    out_path = cfg.output_dir or f"outputs/eval/{name}_{cfg.scene.layout}_seed{cfg.seed}"
    refuse_existing(Path(out_path).expanduser().resolve())
    need = cfg.rounds * (REPLAY_BYTES_PER_ROUND if cfg.rerun else 0) + RESULT_BYTES
    check_free_space(Path(out_path), need, f"{cfg.rounds} rounds' results", "free space")
    cell = GraspCell(cell_config(cfg))  # validates the object set before any folder is made
    workers = min(cfg.workers, cfg.rounds)
    with ExitStack() as stack:
        stack.callback(cell.close)
        # a Ray cluster that cannot be reached fails here, before the folder is made
        stack.enter_context(runner_session(cfg, workers))
        out_dir = prepare_output_dir(out_path)
        stack.enter_context(output_lock(out_dir))
        stack.push(_discard_unfinished(out_dir))  # runs after the workers below have stopped
        t0 = time.perf_counter()
        if workers == 1 and cfg.backend == "local":
            rounds = (_play(cell, policy, cfg, name, out_dir, i) for i in range(cfg.rounds))
        else:
            cell.close()  # each worker makes its own
            probe = stack.enter_context(output_probe(out_dir, cfg))
            rounds = run_rounds(  # dynamic, in round order
                range(cfg.rounds),
                cfg,
                init=_init_worker,
                init_args=(cfg, name, str(out_dir), probe, given),
                task=_worker_round,
                lost_hint="nothing was kept; evaluate again",
            )
            stack.callback(rounds.close)  # its workers stop even if a round fails
        per_round, results = _collect(rounds, cfg, name, out_dir)
        aggregated = aggregate(results) | {"eval_s": time.perf_counter() - t0}
        info = {
            "policy": {"type": name, "path": cfg.policy.path},
            "per_round": per_round,
            "aggregated": aggregated,
            "config": config_to_dict(cfg),
            "versions": versions(),
        }
        write_json(out_dir / "eval_info.json", info)
    _write_table(out_dir, cfg, name, aggregated)
    print(f"wrote {out_dir / 'eval_info.json'}")
    if cfg.rerun:
        print(f"replays: {out_dir / 'replays'} (rerun FILE.rrd)")
    return info


def _checked(cfg: EvalConfig, policy: Policy | None) -> Policy:
    """``policy``, or the one ``cfg.policy`` builds, after every check of ``cfg``."""
    if cfg.rounds < 1:
        raise UserError(f"rounds must be >= 1, got {cfg.rounds}")
    if cfg.interactions < 1:  # else a round has no attempt and GSR reads 0.000 of nothing
        raise UserError(f"interactions must be >= 1, got {cfg.interactions}")
    cfg.validate_runner()
    cfg.scene.validate()
    cfg.camera.validate()
    cfg.interval.validate()
    cfg.executor.validate()
    policy = make_policy(cfg.policy) if policy is None else policy
    fit_camera(policy, cfg.camera)  # a learned policy refuses another camera than its data's
    return policy


def _discard_unfinished(out_dir: Path):
    """An exit callback: remove ``out_dir`` (made by this run) if the block ended in an error
    or an interrupt before ``eval_info.json`` was written."""

    def discard(exc_type, exc, tb) -> bool:
        if exc_type is not None and not (out_dir / "eval_info.json").exists():
            shutil.rmtree(out_dir, ignore_errors=True)
            print(f"removed the unfinished evaluation {out_dir}", file=sys.stderr)
        return False

    return discard


def _collect(rounds, cfg: EvalConfig, name: str, out_dir: Path) -> tuple[list[dict], list]:
    """Each round's row for ``per_round`` and its result, as the rounds finish (replays sent
    back by workers that do not see ``out_dir`` are written here)."""
    results, per_round = [], []
    bar = tqdm(rounds, total=cfg.rounds, unit="round", desc=f"eval {name}")
    for result, wall_s, replay in bar:
        if isinstance(replay, bytes):  # from a worker that does not see out_dir
            path = out_dir / "replays" / f"round_{result.index:03d}.rrd"
            path.parent.mkdir(exist_ok=True)
            path.write_bytes(replay)
            replay = str(path)
        results.append(result)
        row = result.to_dict() | {"wall_s": wall_s}
        if replay is not None:
            row["replay"] = replay
        per_round.append(row)
        agg = aggregate(results)
        bar.set_postfix(gsr=f"{agg['gsr']:.2f}", dr=f"{agg['dr']:.2f}")
    return per_round, results


def _write_table(out_dir: Path, cfg: EvalConfig, name: str, aggregated: dict) -> None:
    keys = ("gsr", "dr", "msr", "attempts", "successes")
    table = markdown_table(
        ["policy", "layout", "objects", "rounds", "GSR", "DR", "MSR", "attempts", "successes"],
        [[name, cfg.scene.layout, cfg.scene.objects, cfg.rounds, *(aggregated[k] for k in keys)]],
    )
    (out_dir / "eval_table.md").write_text(table)
    print(table)
