"""lerobot-train on grasp_mars's own models: the transition views (grasp-mars-export-lerobot
--view=chunks|waypoints), the statistics lerobot hands the policies, TD3's order through
lerobot's loop, and (the integration test) lerobot-train of MARS then MARS-TD3-BC, whose folder
grasp-mars-eval and lerobot-eval both run with the same outcomes."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import SMALL, train_tiny_mars

from grasp_mars.cli import export_lerobot as export_cli
from grasp_mars.constants import ACTION_DIM
from grasp_mars.data import features as F
from grasp_mars.data.chunk_view import ACTION_IS_PAD, next_key
from grasp_mars.data.chunks import load_chunks
from grasp_mars.data.loading import read_columns


def _load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"grasp_mars/{root.name}", root=root)


def _batch(ds, idx) -> dict:
    """Items ``idx`` of a LeRobotDataset, collated as lerobot's DataLoader does."""
    items = [ds[int(i)] for i in idx]
    return {
        k: torch.stack([it[k] for it in items])
        for k, v in items[0].items()
        if isinstance(v, torch.Tensor)
    }


@pytest.fixture(scope="module")
def chunk_view(encoded_reference, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("views") / "chunks"
    flags = ["--view=chunks", f"--dataset.root={encoded_reference}", f"--output_dir={out}"]
    assert export_cli.main(flags) == 0
    return out


@pytest.fixture(scope="module")
def tiny_mars(encoded_reference, tmp_path_factory) -> Path:
    """A small 5-d MARS reading the robot's state (grasp-mars-train, 10 steps)."""
    out = tmp_path_factory.mktemp("mars") / "mars"
    return train_tiny_mars(encoded_reference, out, "--policy.robot_state=true",
                           "--policy.action_dim=5", steps=10)  # fmt: skip


def test_the_chunk_view_holds_each_chunk_as_one_transition(encoded_reference, chunk_view):
    """Frame i of the view is chunk i: s and s' copied from the encoded dataset (s' = s after the
    round's last chunk), the executed waypoints at their indices, the padding, reward, done."""
    chunks, cols = load_chunks(encoded_reference, (F.ENV_STATE, F.STATE))
    depth = read_columns(encoded_reference, [F.DEPTH])[F.DEPTH]
    ds = _load(chunk_view)
    assert len(ds) == len(chunks) and ds.meta.total_episodes == len(np.unique(chunks.episode))
    nxt = np.where(chunks.next_start >= 0, chunks.next_start, chunks.start)
    assert chunks.done.any() and not chunks.done.all()  # both cases are checked
    for i in range(len(chunks)):
        item = ds[i]
        s, s2 = chunks.start[i], nxt[i]
        np.testing.assert_array_equal(item[F.ENV_STATE].numpy(), cols[F.ENV_STATE][s])
        np.testing.assert_array_equal(item[next_key(F.ENV_STATE)].numpy(), cols[F.ENV_STATE][s2])
        np.testing.assert_array_equal(item[next_key(F.STATE)].numpy(), cols[F.STATE][s2])
        np.testing.assert_array_equal(item[F.DEPTH].numpy(), depth[s].reshape(-1))
        np.testing.assert_array_equal(item[next_key(F.DEPTH)].numpy(), depth[s2].reshape(-1))
        np.testing.assert_array_equal(item[F.ACTION].numpy(), chunks.waypoints(ACTION_DIM)[i])
        np.testing.assert_array_equal(item[ACTION_IS_PAD].numpy(), ~chunks.mask[i])
        assert item[F.REWARD].item() == pytest.approx(chunks.reward[i])
        assert bool(item[F.DONE].item()) == bool(chunks.done[i])
        assert int(item["episode_index"]) == np.flatnonzero(np.unique(chunks.episode) ==
                                                            chunks.episode[i])[0]  # fmt: skip
    record = json.loads((chunk_view / "grasp_mars_export.json").read_text())["stats"]
    assert (record["view"], record["segments"], record["frames"]) == (
        "chunks", "interaction", len(chunks)
    )  # fmt: skip


def test_the_waypoint_view_is_the_trainers_frame_transitions(encoded_reference, tmp_path):
    from grasp_mars.training.td3bc import frame_transitions

    out = tmp_path / "waypoints"
    flags = ["--view=waypoints", f"--dataset.root={encoded_reference}", f"--output_dir={out}"]
    assert export_cli.main(flags) == 0
    keys = [F.ENV_STATE, F.ACTION, F.REWARD, F.DONE, "episode_index"]
    cols = read_columns(encoded_reference, keys)
    tr = frame_transitions(cols, ACTION_DIM)
    ds = _load(out)
    assert len(ds) == len(tr.state)
    b = _batch(ds, range(len(ds)))
    np.testing.assert_array_equal(b[F.ENV_STATE].numpy(), cols[F.ENV_STATE][tr.state])
    np.testing.assert_array_equal(
        b[next_key(F.ENV_STATE)].numpy(), cols[F.ENV_STATE][tr.next_state]
    )
    np.testing.assert_array_equal(b[F.ACTION].numpy(), tr.action)
    np.testing.assert_array_equal(b[F.DONE].numpy().reshape(-1), tr.done)
    np.testing.assert_allclose(b[F.REWARD].numpy().reshape(-1), tr.reward)


def test_a_view_of_a_dataset_without_embeddings_is_refused(reference, tmp_path, capsys):
    out = tmp_path / "v"
    flags = ["--view=chunks", f"--dataset.root={reference}", f"--output_dir={out}"]
    assert export_cli.main(flags) == 2
    assert "grasp-mars-encode" in capsys.readouterr().err
    assert not out.exists()


def _meta(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata

    return LeRobotDatasetMetadata(f"grasp_mars/{root.name}", root=root)


def test_lerobots_statistics_give_the_trainers_normalisation(encoded_reference, chunk_view):
    """A MARS model made as lerobot's make_policy makes it, from the view's metadata, takes the
    masked per-waypoint action statistics grasp-mars-train computes, and the states' mean and
    std over the chunks' observations."""
    from grasp_mars.data.chunks import input_states
    from grasp_mars.policies.mars import MarsConfig, MarsPolicy
    from grasp_mars.policies.mars.modeling_mars import STD_EPS
    from grasp_mars.training.mars import MarsTrainer

    meta = _meta(chunk_view)
    cfg = MarsConfig(robot_state=True, action_dim=ACTION_DIM, hidden_dim=16)
    model = MarsPolicy(cfg, dataset_stats=meta.stats, dataset_meta=meta)
    trainer = MarsTrainer(copy.deepcopy(cfg), str(encoded_reference), 8, val_fraction=0.0)
    ref = trainer.policy
    torch.testing.assert_close(model.action_mean, ref.action_mean, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(model.action_std, ref.action_std, atol=1e-5, rtol=1e-4)
    chunks, cols = load_chunks(encoded_reference, (F.ENV_STATE, F.STATE))
    s = input_states(cols, True, True)[chunks.start]
    torch.testing.assert_close(model.state_mean, torch.as_tensor(s.mean(0)), atol=1e-5, rtol=1e-5)
    std = torch.as_tensor(s.std(0)).clamp_min(STD_EPS)
    torch.testing.assert_close(model.state_std, std, atol=1e-4, rtol=1e-4)


def test_a_model_refuses_the_wrong_view(chunk_view):
    from grasp_mars.policies.mars import MarsConfig, MarsPolicy
    from grasp_mars.policies.td3bc.configuration_td3bc import TD3BCConfig
    from grasp_mars.policies.td3bc.modeling_td3bc import TD3BCPolicy

    meta = _meta(chunk_view)
    with pytest.raises(ValueError, match="--segments=plan"):
        MarsPolicy(MarsConfig(segments="plan"), dataset_stats=meta.stats, dataset_meta=meta)
    with pytest.raises(ValueError, match="encoder_states=start"):
        MarsPolicy(MarsConfig(encoder_states="sequence"), dataset_meta=meta)
    with pytest.raises(ValueError, match="--view=waypoints"):
        TD3BCPolicy(TD3BCConfig(), dataset_stats=meta.stats, dataset_meta=meta)


def test_the_heads_batch_targets_are_their_targets(encoded_reference, chunk_view, tiny_mars):
    """Each head's BC targets of a chunk-view batch equal those grasp-mars-train computes from
    the dataset's chunks (the latent head's through MARS's encoder)."""
    from grasp_mars.data.chunks import input_states
    from grasp_mars.policies.mars import MarsPolicy
    from grasp_mars.policies.td3bc.heads import LatentHead, SequenceHead, SingleHead

    mars = MarsPolicy.from_pretrained(tiny_mars)
    chunks, cols = load_chunks(encoded_reference, (F.ENV_STATE, F.STATE))
    states = input_states(cols, True, True)
    b = _batch(_load(chunk_view), range(len(chunks)))
    mask = ~b[ACTION_IS_PAD].bool()
    s = torch.cat([b[F.ENV_STATE], b[F.STATE]], 1)
    for head in (SingleHead(dim=4), SequenceHead(dim=5), LatentHead(mars=mars)):
        want, want_mask = head.targets(chunks, states)
        got, got_mask = head.batch_targets(b[F.ACTION], mask, s[:, None])
        np.testing.assert_allclose(got.numpy(), want, atol=1e-5, err_msg=head.name)
        if want_mask is None:
            assert got_mask is None
        else:
            np.testing.assert_array_equal(got_mask.numpy(), want_mask)


def test_td3_through_lerobots_loop_is_td3bc_train(chunk_view, tiny_mars):
    """lerobot-train's step (forward: the critic's update, the actor's loss every 2nd; lerobot's
    Adam over the actor; update(): the targets) moves every weight of a grasp-map MARS-TD3-BC as
    TD3BC.train does on the same batches, to 1e-6: TD3's order is kept."""
    from lerobot.optim.optimizers import AdamConfig

    from grasp_mars.policies.td3bc.configuration_td3bc import MarsTD3BCConfig
    from grasp_mars.policies.td3bc.core import TD3BC
    from grasp_mars.policies.td3bc.modeling_td3bc import MarsTD3BCPolicy

    meta = _meta(chunk_view)
    cfg = MarsTD3BCConfig(robot_state=True, mars_path=str(tiny_mars), grasp_map=True,
                          hidden_dims=[16, 16], grasp_map_channels=4)  # fmt: skip
    torch.manual_seed(0)
    ours = MarsTD3BCPolicy(cfg, dataset_stats=meta.stats, dataset_meta=meta)
    ref, start = copy.deepcopy(ours), copy.deepcopy(ours.actor)
    assert ours.state_std.ne(1.0).any()  # lerobot's statistics were taken
    optimizer = cfg.get_optimizer_preset().build(ours.get_optim_params())
    assert isinstance(cfg.get_optimizer_preset(), AdamConfig)
    algo = TD3BC(ref.actor, ref.critic, cfg.actor_lr, cfg.critic_lr, discount=cfg.discount,
                 tau=cfg.tau, policy_noise=cfg.policy_noise, noise_clip=cfg.noise_clip,
                 policy_freq=cfg.policy_freq, alpha=cfg.alpha)  # fmt: skip
    ds = _load(chunk_view)
    rng = np.random.default_rng(0)
    for step in range(6):
        batch = _batch(ds, rng.choice(len(ds), size=4, replace=False))
        torch.manual_seed(step)
        ours.train()
        loss, info = ours.forward(batch)
        loss.backward()
        optimizer.step()
        optimizer.zero_grad()
        ours.update()
        assert info["loss"] == pytest.approx(info["critic_loss"])
        assert ("actor_loss" in info) == (step % 2 == 1)
        torch.manual_seed(step)
        ref.train()
        (s, a, s2, r, nd, m), grasps = ref.transition_batch(batch)
        with ref.critic.executed(a, *grasps):
            algo.train(s, a, s2, r, nd, m)
    pairs = {
        "actor": (ours.actor, ref.actor),
        "critic": (ours.critic, ref.critic),
        "actor_target": (ours.td3().actor_target, algo.actor_target),
        "critic_target": (ours.td3().critic_target, algo.critic_target),
    }
    for name, (x, y) in pairs.items():
        for p, q in zip(x.parameters(), y.parameters(), strict=True):
            assert (p - q).abs().max().item() < 1e-6, name
    moved = [(p - q).abs().max().item() for p, q in
             zip(ours.actor.parameters(), start.parameters(), strict=True)]  # fmt: skip
    assert max(moved) > 1e-5  # the actor did learn (3 actor steps)


LEROBOT = {
    cmd: str(Path(sys.executable).with_name(cmd)) for cmd in ("lerobot-train", "lerobot-eval")
}


def _lerobot_train(view: Path, out: Path, *flags: str) -> Path:
    cmd = [
        LEROBOT["lerobot-train"],
        f"--dataset.repo_id=grasp_mars/{view.name}",
        f"--dataset.root={view}",
        f"--output_dir={out}",
        "--batch_size=8",
        "--num_workers=0",
        "--log_freq=5",
        "--policy.push_to_hub=false",
        "--wandb.enable=false",
        *flags,
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    folder = out / "checkpoints" / "last" / "pretrained_model"
    assert (folder / "model.safetensors").is_file()
    return folder


def _lerobot_eval(folder: Path, out: Path, flags: list[str], *env: str) -> list[dict]:
    """lerobot-eval of ``folder`` on 2 rounds of the cell (``flags`` as --env.*), and its rounds."""
    cmd = [
        LEROBOT["lerobot-eval"],
        "--env.type=grasp_cell",
        *env,
        *[f"--env.{f[2:]}" for f in flags],
        f"--policy.path={folder}",
        "--eval.n_episodes=2",
        "--eval.batch_size=1",
        "--seed=0",
        f"--output_dir={out}",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "eval_info.json").is_file()
    return [json.loads(x) for x in (out / "grasp_mars_rounds.jsonl").read_text().splitlines()]


def _grasp_mars_eval(folder: Path, out: Path, flags: list[str]) -> list[dict]:
    from grasp_mars.cli import eval as eval_cli

    args = [f"--policy.path={folder}", "--rounds=2", "--seed=0", *flags, f"--output_dir={out}"]
    assert eval_cli.main(args) == 0
    return json.loads((out / "eval_info.json").read_text())["per_round"]


ROUND_KEYS = ("index", "attempts", "successes", "removed", "interactions", "msr", "interval")


def _same_rounds(got: list[dict], want: list[dict]) -> None:
    assert len(got) == len(want) == 2
    assert [{k: r[k] for k in ROUND_KEYS} for r in got] == [
        {k: r[k] for k in ROUND_KEYS} for r in want
    ]


@pytest.mark.integration  # lerobot-train, lerobot-eval and lerobot-dataset-viz in subprocesses
def test_lerobots_three_tools_train_run_and_show_grasp_mars(reference, chunk_view, tmp_path):
    """The goal's one test of lerobot's own commands on grasp_mars (under 5 minutes):

    - lerobot-train of MARS, then of MARS-TD3-BC on it, on the chunk view: the folder loads
      through grasp_mars's loader and lerobot's make_policy with equal predict_action_chunk
      outputs, and lerobot-eval plays 2 rounds (U{1..16}) with grasp-mars-eval's outcomes;
    - lerobot-train of a small ACT on the interactions export, and lerobot-eval of it (one
      waypoint per step) on 2 rounds, again with grasp-mars-eval's outcomes;
    - lerobot-dataset-viz --save 1 of a recorded round: one action row and one depth image per
      frame of the episode."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import make_policy

    from grasp_mars.envs.configuration_grasp_cell import GraspCellEnvConfig
    from grasp_mars.policies.factory import load_pretrained

    mars = _lerobot_train(chunk_view, tmp_path / "mars", "--policy.type=mars", "--steps=10",
                          "--save_freq=10", "--policy.hidden_dim=32", "--policy.robot_state=true",
                          "--policy.action_dim=5")  # fmt: skip
    bounds = load_pretrained(mars).latent_high - load_pretrained(mars).latent_low
    assert bool((bounds > 0).all()) and not torch.allclose(bounds, torch.full_like(bounds, 2.0))
    folder = _lerobot_train(chunk_view, tmp_path / "td3", "--policy.type=mars_td3bc", "--steps=6",
                            "--save_freq=6", f"--policy.mars_path={mars}",
                            "--policy.robot_state=true", "--policy.grasp_map=true",
                            "--policy.hidden_dims=[32,32]", "--policy.grasp_map_channels=4",
                            "--policy.candidates=4", "--policy.refine_iters=1",
                            "--policy.map_proposals=2")  # fmt: skip
    assert (folder / "encoder").is_dir() and (folder / "mars").is_dir()
    ours = load_pretrained(folder)
    cfg = PreTrainedConfig.from_pretrained(folder)
    cfg.pretrained_path = folder
    theirs = make_policy(cfg, env_cfg=GraspCellEnvConfig())
    assert type(theirs) is type(ours)
    b = _batch(_load(chunk_view), range(3))
    obs = {F.ENV_STATE: b[F.ENV_STATE], F.STATE: b[F.STATE], F.DEPTH: b[F.DEPTH].reshape(3, 64, 64)}
    torch.testing.assert_close(ours.predict_action_chunk(obs), theirs.predict_action_chunk(obs))
    flags = ["--interval.kind=random", *SMALL[:2]]
    _same_rounds(_lerobot_eval(folder, tmp_path / "lerobot_eval", flags),
                 _grasp_mars_eval(folder, tmp_path / "ours", flags))  # fmt: skip

    from test_lerobot_policies import TINY_ACT

    exported = tmp_path / "interactions"
    assert export_cli.main([f"--dataset.root={reference}", f"--output_dir={exported}"]) == 0
    act = _lerobot_train(exported, tmp_path / "act", *TINY_ACT, "--steps=3", "--save_freq=3",
                         "--batch_size=4")  # fmt: skip
    theirs = _lerobot_eval(act, tmp_path / "act_lerobot_eval", SMALL[:2], "--env.mode=waypoint")
    _same_rounds(theirs, _grasp_mars_eval(act, tmp_path / "act_ours", SMALL[:2]))

    _viz_shows_every_frame(reference, tmp_path / "viz")


def _viz_shows_every_frame(root: Path, out: Path) -> None:
    import rerun as rr

    cmd = [str(Path(sys.executable).with_name("lerobot-dataset-viz")),
           f"--repo-id=grasp_mars/{root.name}", f"--root={root}", "--episode-index=0",
           "--save=1", f"--output-dir={out}"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (path,) = out.glob("*.rrd")
    rec = rr.dataframe.load_recording(str(path))
    frames = int(_load(root).meta.episodes["length"][0])
    table = rec.view(index="frame_index", contents="/action/**").select().read_all()
    assert table.num_rows == frames
    images = rec.view(index="frame_index", contents=f"/{F.DEPTH_VIEW}").select().read_all()
    assert images.num_rows == frames


@pytest.mark.parametrize("kind", ["td3bc", "dense_td3bc", "frameskip_td3bc", "multistep_td3bc"])
def test_every_td3bc_type_trains_through_forward(kind, encoded_reference, chunk_view, tmp_path):
    """Each TD3-BC type, built as lerobot's make_policy builds it from its view (the waypoint
    view for the frame-level types), takes lerobot-train steps: forward returns (loss, dict),
    the actor moves on the actor steps only, and the critic on every step."""
    from grasp_mars.policies.factory import get_policy_class
    from grasp_mars.policies.td3bc.configuration_td3bc import TD3BCConfig

    view = chunk_view
    cls = get_policy_class(kind)
    cfg = cls.config_class(hidden_dims=[16, 16])
    if cfg.transition == "frame":
        view = tmp_path / "waypoints"
        flags = ["--view=waypoints", f"--dataset.root={encoded_reference}", f"--output_dir={view}"]
        assert export_cli.main(flags) == 0
    assert isinstance(cfg, TD3BCConfig)
    meta = _meta(view)
    policy = cls(cfg, dataset_stats=meta.stats, dataset_meta=meta)
    optimizer = cfg.get_optimizer_preset().build(policy.get_optim_params())
    ds = _load(view)
    actor0, critic0 = copy.deepcopy(policy.actor), copy.deepcopy(policy.critic)

    def moved(a, b) -> float:
        return max((p - q).abs().max().item() for p, q in
                   zip(a.parameters(), b.parameters(), strict=True))  # fmt: skip

    for step in range(2):
        policy.train()
        loss, info = policy.forward(_batch(ds, range(min(4, len(ds)))))
        assert torch.isfinite(loss) and info["loss"] == pytest.approx(loss.item(), rel=1e-5)
        loss.backward()
        optimizer.step()
        optimizer.zero_grad()
        policy.update()
        assert (moved(policy.actor, actor0) > 0) == (step == 1), step
        assert moved(policy.critic, critic0) > 0


def test_a_view_with_nan_is_refused_naming_column_and_frame(chunk_view, tmp_path):
    """lerobot-train checks no value; the model's construction does (the view's statistics)."""
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq

    from grasp_mars.policies.mars import MarsConfig, MarsPolicy

    bad = tmp_path / "bad"
    shutil.copytree(chunk_view, bad)
    (f,) = sorted((bad / "data").rglob("*.parquet"))
    t = pq.read_table(f).to_pydict()
    t[F.REWARD][2] = float("nan")
    pq.write_table(pa.Table.from_pydict(t, schema=pq.read_schema(f)), f)
    with pytest.raises(ValueError, match=r"next.reward has NaN or infinite values \(frame 2\)"):
        MarsPolicy(MarsConfig(), dataset_meta=_meta(bad))
