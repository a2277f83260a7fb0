"""``make bench``: where a round's wall time goes, and batched IK vs PyBullet's IK.

Prints a table and writes ``bench_results/bench.json``. All ratios compare numbers measured in
this same run (the machine is shared and noisy; absolute times drift).

1. Rounds of the oracle (pile, test objects): wall time split into physics, render, IK,
   ruckig and other, and the ratio round wall time / (physics + render) of the same rounds.
2. 16 top-down targets solved by our batched pytorch-kinematics IK vs a loop of PyBullet's
   ``calculateInverseKinematics`` (100 iterations), both warm-started from the observe pose:
   time ratio and mean TCP position error (measured by the same FK).
3. Depth render time at 64, 96 and 128 pixels, arm hidden (as the cell renders when the arm
   parks), in view as its render proxies, raw and with the self filter (intermittent
   control), and the arm's own meshes self-filtered; goal: the filter <= 2x the hidden render.
4. Depth-encoder throughput vs rendering throughput (images/s, 64 x 64).
5. grasp-mars-generate on the same rounds with 1 and 2 local workers and with 1 and 2 Ray
   workers (``--backend=ray``, a local Ray instance per run): rounds/s end to end and after
   the first wave, their ratios, and whether every run wrote the same dataset.
6. TD3-BC updates/s: our update (grasp_mars.policies.td3bc: TransitionSampler + TD3BC.train)
   vs a minimal sfujim-style reference (numpy replay buffer sampled with randint, copied to
   torch each step, the TD3_BC.py update inline), same batch (128), 512-d states, 256-256
   networks, 3-d and 48-d actions, interleaved in the same run.
7. Wall time of one 15-round evaluation (oracle, the protocol's defaults) with 1 and with 2
   local workers and with 2 Ray workers (the ratios; the per-round results must agree), and of
   the whole ``grasp-mars-demo`` in a fresh folder (skip with --no-demo).
8. The learned policy's decision time per interaction on one core (``--policy``, the shipped
   MARS-TD3-BC by default): render, encode, heightmap, actor, the critic's value maps,
   candidates, refinement, decode; with the fcn grasp-map critic (value maps once per
   observation) against the crop critic (a CNN pass per candidate), the same candidates.

    python scripts/bench.py [--rounds 5] [--ik-repeats 50] [--out bench_results/bench.json]
    python scripts/bench.py --only=generate,evaluation   # some sections only
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
import pybullet
import pybullet_data

from grasp_mars.cell import CellConfig, GraspCell
from grasp_mars.constants import TCP_OFFSET_M, WORKSPACE_ORIGIN_WORLD_M, WORKSPACE_SIZE_M
from grasp_mars.control.action_space import robot_state_of
from grasp_mars.control.kinematics import R_WORLD_LINK6_TOPDOWN, ArmKinematics
from grasp_mars.geometry import CameraConfig
from grasp_mars.policies.scripted import OraclePolicy
from grasp_mars.rollout.loop import run_round
from grasp_mars.sim.camera import Camera
from grasp_mars.sim.robot import ARM_JOINTS, EE_LINK, OBSERVE_Q_RAD, URDF


def bench_rounds(rounds: int) -> dict:
    cell = GraspCell(CellConfig())
    policy = OraclePolicy()
    run_round(cell, policy, seed=1000, index=0)  # warm-up (imports, first loads)
    cell.timers.reset()
    t0 = time.perf_counter()
    for i in range(rounds):
        run_round(cell, policy, seed=1000, index=i + 1)
    wall = time.perf_counter() - t0
    s = cell.timers.snapshot()
    cell.close()
    parts = {k: s.get(k, 0.0) / rounds for k in ("physics", "render", "ik", "ruckig")}
    per_round = wall / rounds
    parts["other"] = per_round - sum(parts.values())
    return {
        "rounds": rounds,
        "round_wall_s": per_round,
        "split_s": parts,
        "ratio_round_over_physics_plus_render": per_round / (parts["physics"] + parts["render"]),
    }


def bench_ik(repeats: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    lo = np.asarray(WORKSPACE_ORIGIN_WORLD_M)
    kin = ArmKinematics()
    client = pybullet.connect(pybullet.DIRECT)
    pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
    robot = pybullet.loadURDF(URDF, useFixedBase=True, physicsClientId=client)
    orn = pybullet.getQuaternionFromEuler([np.pi, 0, 0])  # = R_WORLD_LINK6_TOPDOWN
    offset = R_WORLD_LINK6_TOPDOWN @ np.array([0, 0, TCP_OFFSET_M])
    warm = lo + rng.uniform(0, WORKSPACE_SIZE_M, size=(16, 3))
    kin.ik(warm, OBSERVE_Q_RAD)  # first calls pay torch's one-off set-up: not timed
    kin.ik(warm, OBSERVE_Q_RAD)
    t_ours = t_pb = 0.0
    err_ours, err_pb = [], []
    for _ in range(repeats):
        targets = lo + rng.uniform(0, WORKSPACE_SIZE_M, size=(16, 3))
        t = time.perf_counter()
        res = kin.ik(targets, OBSERVE_Q_RAD)
        t_ours += time.perf_counter() - t
        t = time.perf_counter()
        sols = []
        for x in targets:
            for j, q in zip(ARM_JOINTS, OBSERVE_Q_RAD, strict=True):
                pybullet.resetJointState(robot, j, q, physicsClientId=client)
            sol = pybullet.calculateInverseKinematics(
                robot,
                EE_LINK,
                (x - offset).tolist(),
                orn,
                maxNumIterations=100,
                residualThreshold=1e-5,
                physicsClientId=client,
            )
            sols.append(sol[:6])
        t_pb += time.perf_counter() - t
        err_ours.append(np.linalg.norm(kin.fk(res.q_rad)[0] - targets, axis=1))
        err_pb.append(np.linalg.norm(kin.fk(np.asarray(sols))[0] - targets, axis=1))
    pybullet.disconnect(client)
    return {
        "repeats": repeats,
        "ours_ms_per_16": 1000 * t_ours / repeats,
        "pybullet_loop_ms_per_16": 1000 * t_pb / repeats,
        "time_ratio_ours_over_pybullet": t_ours / t_pb,
        "ours_mean_error_mm": 1000 * float(np.mean(err_ours)),
        "pybullet_mean_error_mm": 1000 * float(np.mean(err_pb)),
    }


def bench_render(repeats: int = 30) -> dict:
    """Depth render time by resolution: the arm out of view (as the cell renders when the arm
    parks), in view as its low-polygon render proxies, raw and self-filtered (as the cell
    renders under intermittent control), and the arm's own visual meshes self-filtered (the
    filter before the proxies); the arm held low over the workspace."""
    cell = GraspCell(CellConfig())
    cell.reset(np.random.default_rng(0))
    robot = cell.robot
    robot.reset(np.array([0.0, 0.3, -1.0, 0.0, 0.7, 0.0]))  # the hand over the workspace
    out = {}

    def timed(render) -> float:
        render()
        t = time.perf_counter()
        for _ in range(repeats):
            render()
        return 1000 * (time.perf_counter() - t) / repeats

    def in_view(cam, filtered: bool):
        with robot.in_view():
            cam.render_depth(filter_bodies=robot.proxy_bodies if filtered else ())

    for side in (64, 96, 128):
        cam = Camera(cell.world, CameraConfig(width=side, height=side))
        pre = f"{side}x{side}_"
        out[pre + "arm_hidden_ms"] = timed(cam.render_depth)
        out[pre + "arm_visible_ms"] = timed(lambda cam=cam: in_view(cam, False))
        out[pre + "arm_filtered_ms"] = timed(lambda cam=cam: in_view(cam, True))
        robot.set_visible(True)
        out[pre + "arm_meshes_filtered_ms"] = timed(
            lambda cam=cam: cam.render_depth(filter_bodies=(robot.body,))
        )
        robot.set_visible(False)
        out[pre + "filter_over_hidden"] = out[pre + "arm_filtered_ms"] / out[pre + "arm_hidden_ms"]
    cell.close()
    return out


def bench_encoder(images: int = 2048) -> dict:
    """Depth-encoder throughput vs rendering throughput at the same (default) resolution."""
    import torch

    from grasp_mars.perception.encoder import DepthEncoder

    cell = GraspCell(CellConfig())
    cell.reset(np.random.default_rng(0))
    cell.render()
    n_render = 200
    t = time.perf_counter()
    frames = [cell.render() for _ in range(n_render)]
    render_ips = n_render / (time.perf_counter() - t)
    cell.close()
    depth = np.stack([frames[i % n_render] for i in range(images)])
    torch.manual_seed(0)
    enc = DepthEncoder()
    enc.encode(depth[:256])  # warm-up
    t = time.perf_counter()
    enc.encode(depth)
    encode_ips = images / (time.perf_counter() - t)
    return {
        "render_images_per_s": render_ips,
        "encode_images_per_s": encode_ips,
        "encode_over_render": encode_ips / render_ips,
    }


def bench_decision(
    policy_path: str,
    repeats: int = 50,
    acting: dict | None = None,
    net: str | None = None,
    channels: int | None = None,
) -> dict:
    """The learned policy's decision per interaction on one core: render the depth image, then
    encode it, reproject the heightmap, run the actor, compute the critic's value maps (fcn),
    rank the candidates, refine, decode; each stage's mean ms over ``repeats`` observations of
    one scene, and the whole ``predict_action_chunk`` (render excluded) over the render time of
    the same run. ``acting``: acting settings to override (``set_acting``: candidates,
    map_proposals, refine_iters, grasp_map_yaw_bins, ...); ``net``: the grasp-map critic's local
    net to time (a folder whose critic is another gets a fresh one of that net: the same work
    per decision, untrained weights); ``channels``: the fcn trunk's channels to time (a fresh
    critic too when the folder's differ)."""
    import torch

    from grasp_mars.data import features as F
    from grasp_mars.policies.factory import load_pretrained

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        policy = load_pretrained(policy_path).eval()
        cfg = policy.config
        other_net = net is not None and cfg.grasp_map_net != net
        other_channels = channels is not None and cfg.grasp_map_channels != channels
        if cfg.grasp_map and (other_net or other_channels):
            cfg.grasp_map_net = net or cfg.grasp_map_net
            cfg.grasp_map_channels = channels or cfg.grasp_map_channels
            policy.critic = policy.build_critic().eval()
        if acting:
            policy.set_acting(**acting)
        k, iters = int(getattr(cfg, "candidates", 0)), int(getattr(cfg, "refine_iters", 0))
        m = int(getattr(cfg, "map_proposals", 0))
        cell = GraspCell(CellConfig())
        cell.reset(np.random.default_rng(0))
        times: dict[str, list[float]] = {}

        def timed(name, fn):
            t = time.perf_counter()
            out = fn()
            times.setdefault(name, []).append(1000 * (time.perf_counter() - t))
            return out

        with torch.no_grad():
            for i in range(repeats + 3):
                depth = timed("render", cell.render)
                d = torch.as_tensor(depth)[None]
                batch = {F.DEPTH: d}
                s = timed("encode", lambda d=d: policy.encoder(d))
                if cfg.robot_state:  # the arm's own state, as the round loop gives it
                    batch[F.STATE] = torch.as_tensor(cell.robot_state())[None]
                    s = torch.cat([s, robot_state_of(batch[F.STATE], cfg.reads_yaw)], -1)
                st = timed("heightmap", lambda s=s, d=d: policy.heightmap_states(s, d))
                s_n = policy.normalize_state(st)
                a = timed("actor", lambda s_n=s_n: policy.actor(s_n))
                if k > 0 or m > 0:
                    policy.reseed_candidates(i)
                    maps = timed("value_maps", partial(policy.value_maps, s_n))
                    if m > 0 and maps is not None:
                        timed("map_proposals", partial(policy.map_proposals, s_n, a, m, maps))
                    cand, q = timed("candidates", partial(policy.candidates, s_n, a, k, maps))
                    if iters > 0:
                        elites = cfg.refine_elites
                        refine = partial(policy.refine, s_n, cand, q, k or m, iters, elites, maps)
                        cand, q = timed("refine", refine)
                    a = cand[torch.arange(1), q.argmax(1)]
                timed("decode", lambda st=st, a=a: policy.actions_to_sequence(st, a))
                policy.reseed_candidates(i)
                timed("decision_total", lambda b=batch: policy.predict_action_chunk(b))
        cell.close()
    finally:
        torch.set_num_threads(threads)
    ms = {name: float(np.mean(v[3:])) for name, v in times.items()}  # 3 warm-up decisions
    return {
        "policy": str(policy_path),
        "grasp_map_net": getattr(cfg, "grasp_map_net", None) if cfg.grasp_map else None,
        "grasp_map_channels": getattr(cfg, "grasp_map_channels", None) if cfg.grasp_map else None,
        "candidates": k,
        "map_proposals": m,
        "yaw_bins": int(getattr(cfg, "grasp_map_yaw_bins", 0)),
        "refine_iters": iters,
        "ms": ms,
        "decision_over_render": ms["decision_total"] / ms["render"],
    }


def _steady_rounds_per_s(per_round: list[dict], workers: int) -> float:
    """Rounds/s after the first wave: (n - w) rounds between the w-th and the n-th finished
    round, as the driver saw them; start-up (a Ray instance, workers importing torch) and the
    final merge fall outside it."""
    done = sorted(r["done_at_s"] for r in per_round)
    w = min(workers, len(done) - 1)
    return (len(done) - w) / (done[-1] - done[w - 1])


def _data_digest(root: Path) -> str:
    import hashlib

    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((root / "data").rglob("*.parquet"))
    table = pa.concat_tables([pq.read_table(f) for f in files])
    h = hashlib.sha256()
    for name in sorted(table.column_names):
        h.update(name.encode())
        h.update(repr(table.column(name).to_pylist()).encode())
    return h.hexdigest()


BEFORE_NET = "crop"
"""The grasp-map critic of the policies trained before the wrist turned (a CNN per candidate's
crop): the decision's baseline, the folder's own candidates and refinement, the same run."""


FAST_ACTING = {
    "candidates": 16,
    "map_proposals": 8,
    "refine_iters": 1,
    "grasp_map_yaw_bins": 8,
    "failure_memory": True,
}
"""A faster selection, timed beside the recipe's: it grasped worse under U{1..16} (0.78 against
0.93 packed, one scene set; docs/benchmarks.md), so the goal (<= 10 ms) is read on the
recipe's."""


def _decisions(policy_path: str) -> dict:
    """The policy's decision with the fcn critic's value maps under the recipe's selection (its
    candidates, map proposals, refinement and failure memory) and trunk (its channels), and
    beside it in the same run under FAST_ACTING and with the crop critic and the folder's own
    selection."""
    from grasp_mars.experiments.pipeline import PipelineConfig, selection

    recipe, channels = selection(PipelineConfig())[0], PipelineConfig().grasp_map_channels
    out = bench_decision(policy_path, net="fcn", acting=recipe, channels=channels)
    out["fast"] = bench_decision(policy_path, net="fcn", acting=FAST_ACTING, channels=channels)
    out["before"] = bench_decision(policy_path, net=BEFORE_NET)
    return out


SECTIONS = (
    "decision",
    "td3bc",
    "evaluation",
    "demo",
    "ik",
    "render",
    "encoder",
    "round",
    "generate",
    "view",
)
"""What ``make bench`` measures, in the order it runs them (``--only`` picks some)."""

GENERATE_RUNS = (("local", 1), ("local", 2), ("ray", 2), ("ray", 1))
"""The generation benchmark's runs, in this order: (backend, workers)."""


def bench_generate(rounds: int) -> dict:
    """grasp-mars-generate on the same rounds with 1 and 2 local workers and 1 and 2 Ray
    workers (each run starting its own local Ray instance): throughput end to end and after the
    first wave, time per round over its own physics + render time, and the datasets' digests."""
    import os
    import tempfile

    from grasp_mars.cli.generate import GenerateConfig, generate

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("HF_DATASETS_CACHE", str(Path(tmp) / "hf_cache"))
        for backend, workers in GENERATE_RUNS:
            name = f"{backend}_{workers}"
            root = Path(tmp) / name
            t0 = time.perf_counter()
            stats = generate(
                GenerateConfig(
                    output_dir=str(root), rounds=rounds, workers=workers, seed=0, backend=backend
                )
            )
            wall = time.perf_counter() - t0
            per_round = json.loads((root / "generate_stats.json").read_text())["per_round"]
            sim = sum(r["physics_s"] + r["render_s"] for r in per_round)
            rec = sum(r["record_wall_s"] for r in per_round)
            wr = sum(r["write_wall_s"] for r in per_round)
            out[name] = {
                "wall_s": wall,
                "rounds_per_s": rounds / wall,
                "steady_rounds_per_s": _steady_rounds_per_s(per_round, workers),
                "first_round_done_s": min(r["done_at_s"] for r in per_round),
                "record_plus_write_over_physics_plus_render": (rec + wr) / sim,
                "record_over_physics_plus_render": rec / sim,
                "bytes_per_round": stats["bytes_per_round"],
                "digest": _data_digest(root),
            }
    out["speedup_2_over_1"] = out["local_2"]["rounds_per_s"] / out["local_1"]["rounds_per_s"]
    out["same_dataset"] = len({out[f"{b}_{w}"]["digest"] for b, w in GENERATE_RUNS}) == 1
    for measure in ("rounds_per_s", "steady_rounds_per_s"):
        out[f"ray_over_local_2_{measure}"] = out["ray_2"][measure] / out["local_2"][measure]
        out[f"ray_2_over_1_{measure}"] = out["ray_2"][measure] / out["ray_1"][measure]
    return out


def _sfujim_reference(state, action, next_state, reward, not_done, actor, critic, batch):
    """sfujim/TD3_BC's ReplayBuffer.sample + TD3_BC.train (tests/sfujim_reference.py, the copy
    the number-for-number test checks), for the ratio."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from sfujim_reference import SfujimTD3BC, replay_sample

    ref = SfujimTD3BC(actor, critic, actor_lr=1e-4, critic_lr=3e-4)

    def update():
        ref.train(*replay_sample(state, action, next_state, reward, not_done, batch), stats=False)

    return update


def bench_td3bc(updates: int = 300, frames: int = 20000, repeats: int = 3) -> dict:
    import torch

    from grasp_mars.policies.td3bc.core import TD3BC, Actor, Critic
    from grasp_mars.training.td3bc import Transitions, TransitionSampler

    torch.set_num_threads(torch.get_num_threads())
    rng = np.random.default_rng(0)
    states = rng.normal(size=(frames, 512)).astype(np.float32)
    mean, std = torch.as_tensor(states.mean(0)), torch.as_tensor(states.std(0) + 1e-3)
    out = {}
    for act_dim in (3, 48):
        actions = rng.uniform(-1, 1, size=(frames, act_dim)).astype(np.float32)
        reward = rng.normal(size=frames).astype(np.float32)
        done = rng.random(frames) < 0.01
        nxt = np.minimum(np.arange(frames) + 1, frames - 1)
        tr = Transitions(np.arange(frames), nxt, actions, reward, done, np.zeros(frames, int))
        sampler = TransitionSampler(states, tr, lambda s: (s - mean) / std)
        torch.manual_seed(0)
        ours = TD3BC(Actor(512, act_dim, [256, 256]), Critic(512, act_dim, [256, 256]), 1e-4, 3e-4)
        norm = (states - states.mean(0)) / (states.std(0) + 1e-3)
        ref = _sfujim_reference(
            norm, actions, norm[nxt], reward[:, None], (1.0 - done)[:, None].astype(np.float32),
            Actor(512, act_dim, [256, 256]), Critic(512, act_dim, [256, 256]), 128,
        )  # fmt: skip
        for _ in range(20):  # warm-up (allocator, first-call overheads)
            ours.train(*sampler.batch(rng.integers(0, frames, size=128)), stats=False)
            ref()
        t_ours = t_ref = 0.0
        for _ in range(repeats):  # interleaved, so drift hits both alike
            t0 = time.perf_counter()
            for _ in range(updates):  # as in training: statistics only on log lines
                ours.train(*sampler.batch(rng.integers(0, frames, size=128)), stats=False)
            t_ours += time.perf_counter() - t0
            t0 = time.perf_counter()
            for _ in range(updates):
                ref()
            t_ref += time.perf_counter() - t0
        n = updates * repeats
        out[f"action_dim_{act_dim}"] = {
            "ours_updates_per_s": n / t_ours,
            "reference_updates_per_s": n / t_ref,
            "ratio_ours_over_reference": t_ref / t_ours,
        }
    return out


def bench_view(frames: int = 1000, samples: int = 300) -> dict:
    """lerobot's loader on a chunk view (grasp-mars-export-lerobot --view=chunks) of random
    data: ms per sample with s' in the frame (the view's layout, the depth flat), with s' asked
    for through observation_delta_indices [0, 1] (the layout it replaced) and with the depth as
    (64, 64); each layout written once, the three timed interleaved."""
    import tempfile

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from grasp_mars.data import chunk_view, writer
    from grasp_mars.data import features as F

    rng = np.random.default_rng(0)
    source = {
        F.ENV_STATE: {"dtype": "float32", "shape": [512], "names": None},
        F.STATE: {"dtype": "float32", "shape": [5], "names": None},
        F.DEPTH: {"dtype": "float32", "shape": [64, 64], "names": None},
    }
    flat = chunk_view.view_features(source, chunk_view.CHUNKS)
    square = {k: dict(v) for k, v in flat.items()}
    for k in (F.DEPTH, chunk_view.next_key(F.DEPTH)):
        square[k]["shape"] = (64, 64)
    delta = {k: v for k, v in square.items() if not k.startswith("observation.next.")}

    def frame(feats: dict) -> dict:
        out = {}
        for k, f in feats.items():
            shape = tuple(f["shape"])
            out[k] = (
                (rng.random(shape) < 0.1)
                if f["dtype"] == "bool"
                else rng.random(shape, dtype=np.float32)
            )
        return out

    per_ep = 10
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        sets = {}
        for name, feats in (("inline_flat", flat), ("inline_64x64", square), ("delta", delta)):
            root = Path(tmp) / name
            eps = ([frame(feats) for _ in range(per_ep)] for _ in range(frames // per_ep))
            writer.write_episodes(root, f"bench/{name}", feats, eps)
            deltas = (
                {k: [0.0, 1.0 / F.FPS] for k in feats if k.startswith("observation.")}
                if name == "delta"
                else None
            )
            sets[name] = LeRobotDataset(f"bench/{name}", root=root, delta_timestamps=deltas)
            sets[name][0]
        t = {name: 0.0 for name in sets}
        idx = rng.integers(0, frames, size=samples)
        for part in np.array_split(idx, 3):  # interleaved, so drift hits all alike
            for name, ds in sets.items():
                t0 = time.perf_counter()
                for i in part:
                    ds[int(i)]
                t[name] += time.perf_counter() - t0
        for name in sets:
            out[f"{name}_ms_per_sample"] = 1000 * t[name] / samples
    out["delta_over_inline_flat"] = out["delta_ms_per_sample"] / out["inline_flat_ms_per_sample"]
    out["square_over_flat"] = out["inline_64x64_ms_per_sample"] / out["inline_flat_ms_per_sample"]
    return out


def bench_eval(rounds: int = 15) -> dict:
    """The same evaluation with 1 and 2 local workers and with 2 Ray workers (a local Ray
    instance, its start-up included): wall times, ratios, and whether the metrics agree."""
    import tempfile

    from grasp_mars.cli.eval import EvalConfig, evaluate

    out: dict = {"rounds": rounds}
    with tempfile.TemporaryDirectory() as d:
        for name, w, backend in (
            ("workers_1", 1, "local"),
            ("workers_2", 2, "local"),
            ("ray_2", 2, "ray"),
        ):
            t0 = time.perf_counter()
            info = evaluate(
                EvalConfig(rounds=rounds, output_dir=f"{d}/{name}", workers=w, backend=backend)
            )
            out[name] = {
                "wall_s": time.perf_counter() - t0,
                "per_round": [
                    {k: v for k, v in r.items() if k != "wall_s"} for r in info["per_round"]
                ],
                "gsr": info["aggregated"]["gsr"],
                "msr": info["aggregated"]["msr"],
            }
    w1, w2, r2 = out["workers_1"], out["workers_2"], out["ray_2"]
    out["wall_s"] = w1["wall_s"]
    out["speedup_2_over_1"] = w1["wall_s"] / w2["wall_s"]
    out["ray_over_local_2"] = w2["wall_s"] / r2["wall_s"]
    out["same_metrics"] = w1["per_round"] == w2["per_round"] == r2["per_round"]
    for run in (w1, w2, r2):
        del run["per_round"]
    return out


def bench_demo() -> dict:
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "grasp_mars.cli.demo", f"--output_dir={d}/demo"],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        wall = time.perf_counter() - t0
    return {"wall_s": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="oracle rounds to time")
    ap.add_argument("--ik-repeats", type=int, default=50, help="16-target IK batches to time")
    ap.add_argument(
        "--gen-rounds",
        type=int,
        default=16,
        help="rounds of each generation run (local and Ray, 1 and 2 workers; 0 skips them)",
    )
    ap.add_argument("--td3bc-updates", type=int, default=200, help="TD3-BC updates per repeat (8)")
    ap.add_argument("--eval-rounds", type=int, default=15, help="rounds of the timed evaluation")
    ap.add_argument("--no-demo", action="store_true", help="do not time grasp-mars-demo")
    ap.add_argument(
        "--policy",
        default="results/pretrained/mars_td3bc",
        help="policy folder whose decision time is measured ('' skips it)",
    )
    ap.add_argument("--out", default="bench_results/bench.json", help="JSON output path")
    ap.add_argument(
        "--only",
        default="",
        help=f"comma-separated sections to run, of {','.join(SECTIONS)} (default: all)",
    )
    args = ap.parse_args()
    only = [x for x in args.only.split(",") if x] or list(SECTIONS)
    unknown = sorted(set(only) - set(SECTIONS))
    if unknown:
        ap.error(f"unknown --only sections {unknown}; choose from {list(SECTIONS)}")
    run = {
        "decision": lambda: _decisions(args.policy) if args.policy else None,
        "td3bc": lambda: bench_td3bc(args.td3bc_updates, repeats=8),
        "evaluation": lambda: bench_eval(args.eval_rounds),
        "demo": lambda: None if args.no_demo else bench_demo(),
        "ik": lambda: bench_ik(args.ik_repeats),
        "render": bench_render,
        "encoder": bench_encoder,
        "round": lambda: bench_rounds(args.rounds),
        "generate": lambda: bench_generate(args.gen_rounds) if args.gen_rounds > 0 else None,
        "view": bench_view,
    }
    res = {name: run[name]() if name in only else None for name in SECTIONS}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    report(res, args)
    print(f"\nwrote {out}")


def report(res: dict, args) -> None:
    """The tables of the sections that ran."""
    rounds, ik, render, encoder = res["round"], res["ik"], res["render"], res["encoder"]
    gen, td3bc, evaluation = res["generate"], res["td3bc"], res["evaluation"]
    demo, decision, view = res["demo"], res["decision"], res.get("view")
    if view is not None:
        print("\n| lerobot's loader, chunk view, 1,000 frames | ms per sample |\n|---|---|")
        print(
            f"| s' in the frame, depth flat (the view) | {view['inline_flat_ms_per_sample']:.2f} |"
        )
        print(f"| s' in the frame, depth (64, 64) | {view['inline_64x64_ms_per_sample']:.2f} |")
        print(f"| s' through delta indices [0, 1] | {view['delta_ms_per_sample']:.2f} |")
        print(f"| **delta / the view** | {view['delta_over_inline_flat']:.2f} |")
        print(f"| **(64, 64) / flat** | {view['square_over_flat']:.2f} |")
    if rounds is not None:
        sp = rounds["split_s"]
        print("\n| round (oracle, pile) | seconds |\n|---|---|")
        print(f"| wall per round | {rounds['round_wall_s']:.3f} |")
        for k, v in sp.items():
            print(f"| {k} | {v:.3f} |")
        print(
            f"| **ratio round / (physics + render)** (goal <= 1.2) | "
            f"{rounds['ratio_round_over_physics_plus_render']:.3f} |"
        )
    if ik is not None:
        print("\n| IK, 16 targets | ours (batched pk) | PyBullet loop |\n|---|---|---|")
        print(f"| ms | {ik['ours_ms_per_16']:.2f} | {ik['pybullet_loop_ms_per_16']:.2f} |")
        print(
            f"| mean error mm | {ik['ours_mean_error_mm']:.4f} | "
            f"{ik['pybullet_mean_error_mm']:.4f} |"
        )
        print(
            f"| **time ratio ours / PyBullet** (goal <= 1.0) | "
            f"{ik['time_ratio_ours_over_pybullet']:.3f} | |"
        )
    if render is not None:
        print("\n| depth render | ms |\n|---|---|")
        for k, v in render.items():
            print(f"| {k} | {v:.2f} |")
    if encoder is not None:
        print("\n| depth encoder (64x64) | images/s |\n|---|---|")
        print(f"| render, arm hidden | {encoder['render_images_per_s']:.0f} |")
        print(f"| encode (batch 256) | {encoder['encode_images_per_s']:.0f} |")
        print(
            f"| **encode / render** (encoding must not dominate) | "
            f"{encoder['encode_over_render']:.2f} |"
        )
    if gen is not None:
        runs = [gen[f"{b}_{w}"] for b, w in GENERATE_RUNS]
        names = " | ".join(f"{b}, {w} worker{'s' * (w > 1)}" for b, w in GENERATE_RUNS)
        print(f"\n| grasp-mars-generate, {args.gen_rounds} rounds | {names} |")
        print("|---|" + "---|" * len(runs))

        def row(label, fmt, key):
            print(f"| {label} | " + " | ".join(fmt.format(r[key]) for r in runs) + " |")

        row("wall s (incl. start-up and merge)", "{:.1f}", "wall_s")
        row("first round finished at s", "{:.1f}", "first_round_done_s")
        row("rounds/s, end to end", "{:.3f}", "rounds_per_s")
        row("rounds/s after the first wave", "{:.3f}", "steady_rounds_per_s")
        row(
            "(record + write) / (physics + render) (goal <= 1.2)",
            "{:.3f}",
            "record_plus_write_over_physics_plus_render",
        )
        print(
            "| MB per round | "
            + " | ".join(f"{r['bytes_per_round'] / 1e6:.2f}" for r in runs)
            + " |"
        )
        print(f"\nsame dataset (digest of every column) from every run: {gen['same_dataset']}")
        print("\n| generation ratios | end to end | after the first wave |\n|---|---|---|")
        print(f"| **local 2 workers / 1** (goal >= 1.8) | {gen['speedup_2_over_1']:.2f} | |")
        for label, k in (
            ("**Ray / local, 2 workers** (goal >= 0.95)", "ray_over_local_2"),
            ("**Ray 2 workers / 1** (goal >= 1.8)", "ray_2_over_1"),
        ):
            print(
                f"| {label} | {gen[k + '_rounds_per_s']:.2f} | "
                f"{gen[k + '_steady_rounds_per_s']:.2f} |"
            )
    if td3bc is not None:
        print("\n| TD3-BC update, batch 128, 512-d states | ours/s | sfujim-style/s | ratio |")
        print("|---|---|---|---|")
        for k, v in td3bc.items():
            print(
                f"| {k} | {v['ours_updates_per_s']:.0f} | {v['reference_updates_per_s']:.0f} | "
                f"**{v['ratio_ours_over_reference']:.2f}** (goal >= 1.0) |"
            )
    if evaluation is not None:
        print(
            f"\n| wall time | s |\n|---|---|\n| one {evaluation['rounds']}-round evaluation "
            f"(oracle) (goal <= 300) | {evaluation['wall_s']:.0f} |"
        )
        print(
            f"| the same, --workers=2 | {evaluation['workers_2']['wall_s']:.0f} "
            f"(**{evaluation['speedup_2_over_1']:.2f}x**, same metrics: "
            f"{evaluation['same_metrics']}) |"
        )
        print(
            f"| the same, --workers=2 --backend=ray | {evaluation['ray_2']['wall_s']:.0f} "
            f"(Ray / local speed **{evaluation['ray_over_local_2']:.2f}**, start-up included) |"
        )
    if demo is not None:
        print(f"| grasp-mars-demo, fresh folder (goal <= 600) | {demo['wall_s']:.0f} |")
    if decision is not None:
        print(
            f"\n| decision per interaction, one core ({decision['policy']}, "
            f"{decision['grasp_map_net']} grasp-map critic, {decision['yaw_bins']} yaw bins, "
            f"{decision['candidates']} candidates + {decision['map_proposals']} map proposals, "
            f"{decision['refine_iters']} refinements) | ms |"
        )
        print("|---|---|")
        for name, v in decision["ms"].items():
            goal = " (goal <= 10)" if name == "decision_total" else ""
            print(f"| {name}{goal} | {v:.2f} |")
        print(f"| decision / render | {decision['decision_over_render']:.2f} |")
        before, fast = decision["before"], decision["fast"]
        total = decision["ms"]["decision_total"]
        print(
            f"| a faster selection ({fast['candidates']} candidates + "
            f"{fast['map_proposals']} map proposals, {fast['refine_iters']} refinements, "
            f"{fast['yaw_bins']} yaw bins; grasps worse under U{{1..16}}) | "
            f"{fast['ms']['decision_total']:.2f} |"
        )
        print(
            f"| the folder's own selection with the {before['grasp_map_net']} critic (a CNN pass "
            "per candidate, the critic before the value maps) | "
            f"{before['ms']['decision_total']:.2f} "
            f"(ratio **{total / before['ms']['decision_total']:.2f}**) |"
        )


if __name__ == "__main__":
    main()
