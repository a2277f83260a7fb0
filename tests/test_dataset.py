"""grasp-mars-generate: LeRobot round trip, chunks, determinism across workers, kill -9 and
resume, refusals. Small rounds (2 objects, 2 interactions) keep it fast."""

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import kill_9_after_the_first_round, run_generate

from grasp_mars.constants import HORIZON
from grasp_mars.control.action_space import schedule_commands
from grasp_mars.data import features as F


def data_table(root: Path):
    files = sorted((root / "data").rglob("*.parquet"))
    import pyarrow as pa

    return pa.concat_tables([pq.read_table(f) for f in files])


def load(root: Path, **kw):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"grasp_mars/{root.name}", root=root, **kw)


def test_round_trip_keys_shapes_and_counts(reference):
    """The dataset loads offline with every key, dtype and shape; one episode per round."""
    ds = load(reference)
    stats = json.loads((reference / "generate_stats.json").read_text())
    assert ds.num_episodes == 3 and ds.fps == F.FPS
    assert ds.num_frames == stats["stats"]["frames"] == sum(r["frames"] for r in stats["per_round"])
    spec = F.dataset_features(64, 64)
    for key, feat in spec.items():
        assert ds.meta.features[key]["dtype"] == feat["dtype"]
        assert tuple(ds.meta.features[key]["shape"]) == tuple(feat["shape"])
    item = ds[0]
    assert item[F.DEPTH].shape == (64, 64) and item[F.DEPTH].dtype.is_floating_point
    assert 0.3 < float(item[F.DEPTH].min()) and float(item[F.DEPTH].max()) <= 2.0
    assert item[F.ACTION].shape == (5,) and item[F.OBJECTS].shape == (48,)
    assert ds.meta.features[F.ACTION]["names"] == ["x", "y", "z", "yaw", "gripper"]
    t = data_table(reference).to_pydict()
    sources = np.array(t[F.YAW_SOURCE]).ravel()
    yaw = np.array(t[F.ACTION])[:, 3]
    key = np.array(t["episode_index"]) * 100 + np.array(t[F.INTERACTION_INDEX]).ravel()
    picks = {F.YAW_SOURCES.index(k) for k in ("axis_noise", "uniform")}
    for k in np.unique(key):  # each recorded plan: one yaw, drawn one way (depth picks)
        assert len(set(sources[key == k])) == 1 and set(sources[key == k]) <= picks
        assert np.ptp(yaw[key == k]) == 0 and -1 <= yaw[key == k][0] < 1
    assert bool(item[F.FRESH]) and int(item[F.WAYPOINT_INDEX]) == 0
    assert (reference / "generate_config.json").exists()
    assert not (reference / "rounds").exists()


def test_frames_follow_the_interaction_layout(reference):
    """Fixed intervals: each interaction is 16 frames, waypoints 0..15, fresh only at 0; sim time
    increases; done only on each round's last frame."""
    t = data_table(reference).to_pydict()
    ep = np.array(t["episode_index"])
    wp = (
        np.array(t[F.WAYPOINT_INDEX]).ravel()
        if np.ndim(t[F.WAYPOINT_INDEX][0])
        else np.array(t[F.WAYPOINT_INDEX])
    )
    fresh = np.array(t[F.FRESH]).ravel()
    done = np.array(t[F.DONE]).ravel()
    sim_t = np.array(t[F.SIM_TIME]).ravel()
    for e in range(3):
        m = ep == e
        assert np.array_equal(wp[m], np.tile(np.arange(HORIZON), m.sum() // HORIZON))
        assert np.array_equal(fresh[m], wp[m] == 0)
        assert done[m][-1] and not done[m][:-1].any()
        assert np.all(np.diff(sim_t[m]) > 0)


def test_action_chunks_load_as_16_by_4_with_pad_mask(reference):
    """delta_timestamps gives (16, 5) chunks (hand target, yaw, gripper command): at a fresh frame,
    the interaction's sequence; at the round's end, padded."""
    ds = load(reference, delta_timestamps={F.ACTION: [i / F.FPS for i in range(HORIZON)]})
    plain = load(reference)
    first = ds[0]
    assert first[F.ACTION].shape == (HORIZON, 5)
    assert np.array_equal(first[F.ACTION].numpy()[:, -1], schedule_commands())
    assert not first["action_is_pad"].any()
    expected = np.stack([plain[i][F.ACTION].numpy() for i in range(HORIZON)])
    assert np.array_equal(first[F.ACTION].numpy(), expected)
    last_of_round0 = int(np.flatnonzero(np.array(plain.hf_dataset["episode_index"]) == 0)[-1])
    assert ds[last_of_round0]["action_is_pad"].sum() == HORIZON - 1


@pytest.mark.integration  # forks worker processes
def test_a_dataset_from_before_the_gripper_command_is_refused(reference, tmp_path, capsys):
    """An action of (x, y, z) alone is a dataset recorded before the gripper joined the action:
    refused in one line by every reader (never read as if its gripper were open), untouched."""
    import shutil

    from grasp_mars.cli import encode as encode_cli
    from grasp_mars.data.chunks import load_chunks

    old = tmp_path / "old"
    shutil.copytree(reference, old)
    info_path = old / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["features"][F.ACTION] |= {"shape": [3], "names": ["x", "y", "z"]}
    info_path.write_text(json.dumps(info))
    before = info_path.read_bytes()
    with pytest.raises(ValueError, match="recorded before the gripper command and the yaw joined"):
        load_chunks(old, extra_keys=())
    info["features"][F.ACTION] |= {"shape": [4], "names": ["x", "y", "z", "gripper"]}
    info_path.write_text(json.dumps(info))
    with pytest.raises(ValueError, match="recorded before the yaw joined the action"):
        load_chunks(old, extra_keys=())
    info["features"][F.ACTION] |= {"shape": [5], "names": F.ACTION_NAMES}
    info["features"][F.LEGACY_OBJECTS] = info["features"].pop(F.OBJECTS)
    info_path.write_text(json.dumps(info))
    with pytest.raises(ValueError, match="older format .* record it again"):
        load_chunks(old, extra_keys=())
    info["features"][F.ACTION] |= {"shape": [3], "names": ["x", "y", "z"]}
    info_path.write_text(json.dumps(info))
    before = info_path.read_bytes()
    out = tmp_path / "encoded"
    shipped = Path(__file__).parents[1] / "results" / "pretrained" / "encoder"
    flags = [f"--dataset.root={old}", f"--encoder.path={shipped}", f"--output_dir={out}"]
    rc = encode_cli.main(flags)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1 and "record it again with grasp-mars-generate" in err[0]
    assert info_path.read_bytes() == before and not out.exists()


def test_two_workers_give_the_same_dataset(reference, tmp_path):
    """Round i depends only on (seed, i): 2 workers write exactly what 1 worker wrote."""
    out = tmp_path / "w2"
    assert run_generate(out, "--rounds=3", "--workers=2") == 0
    assert data_table(out).equals(data_table(reference))


@pytest.mark.integration  # a process killed mid-run
def test_kill_9_then_resume_equals_uninterrupted(reference, tmp_path):
    """SIGKILL mid-run keeps finished rounds loadable; --resume=true completes the same dataset."""
    out = tmp_path / "killed"
    first = kill_9_after_the_first_round(out)
    shard = load(first)
    assert shard.num_episodes == 1 and shard.num_frames > 0
    assert run_generate(out, "--rounds=3", "--resume=true") == 0
    assert data_table(out).equals(data_table(reference))


def test_existing_output_dir_is_refused_and_untouched(reference, capsys):
    before = {p: p.stat().st_mtime_ns for p in reference.rglob("*")}
    capsys.readouterr()
    assert run_generate(reference, "--rounds=3") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "already exists" in err[0] and "--resume" in err[0]
    assert {p: p.stat().st_mtime_ns for p in reference.rglob("*")} == before


def test_resume_with_another_config_is_refused(reference, capsys):
    capsys.readouterr()
    assert run_generate(reference, "--rounds=4", "--resume=true") == 2
    assert "rounds" in capsys.readouterr().err


def test_resume_of_a_complete_dataset_does_nothing(reference, capsys):
    assert run_generate(reference, "--rounds=3", "--resume=true") == 0
    assert "already complete" in capsys.readouterr().out


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--interval.kind=sometimes"], "interval.kind"),
        (["--interval.max=17"], "interval.max"),
        (["--interval.mix=[fixed16,sometimes3]"], "interval.mix entries are fixed<N> or random<N>"),
        (["--interval.waypoints=0"], "interval.waypoints must be >= 1"),
        (["--policy.type=nope"], "policy.type"),
        (["--scene.objects=/nowhere/*.urdf"], "matches no URDF"),
    ],
)
def test_bad_flags_are_one_line_errors(tmp_path, capsys, flags, message):
    assert run_generate(tmp_path / "bad", "--rounds=1", *flags) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "bad").exists()


def test_random_intervals_cut_sequences(tmp_path):
    """interval.kind=random: each interaction runs 1..max waypoints from its own sequence, and
    the round executes 1.5 x interactions x 16 waypoints (unless it clears the table)."""
    out = tmp_path / "rand"
    assert run_generate(out, "--rounds=1", "--interval.kind=random", "--interval.max=5") == 0
    t = data_table(out).to_pydict()
    inter = np.array(t[F.INTERACTION_INDEX]).ravel()
    wp = np.array(t[F.WAYPOINT_INDEX]).ravel()
    fresh = np.array(t[F.FRESH]).ravel()
    sizes = np.bincount(inter)
    assert sizes.max() <= 5 and sizes.min() >= 1 and len(sizes) > 2 * 16 // 5
    for k in range(len(sizes)):
        assert np.array_equal(wp[inter == k], np.arange(sizes[k]))
    assert np.array_equal(fresh, wp == 0)
    assert np.array_equal(np.array(t[F.INTERVAL]).ravel(), sizes[inter])  # nothing masked
    cleared = json.loads((out / "generate_stats.json").read_text())["per_round"][0]
    if cleared["removed"] < cleared["objects"]:
        assert len(wp) == int(1.5 * 2 * HORIZON)


def test_lerobot_sees_our_depth_camera_and_no_privileged_input(reference):
    """LeRobot sees the depth image as the dataset's camera, the frame's own depth as the 8-bit
    camera image, and never the privileged object poses as an input (lerobot-dataset-viz of a
    round: test_lerobot_train's test of lerobot's three tools)."""
    from lerobot.datasets.utils import dataset_to_policy_features

    from grasp_mars.data.lerobot_format import depth_image

    ds = load(reference, episodes=[0])
    assert ds.meta.camera_keys == [F.DEPTH_VIEW]
    inputs = dataset_to_policy_features(ds.meta.features)
    assert F.OBJECTS in ds.meta.features and not any("objects" in k for k in inputs)
    item = ds[3]
    want = depth_image(item[F.DEPTH].numpy())
    np.testing.assert_allclose(item[F.DEPTH_VIEW].numpy(), np.moveaxis(want, -1, 0) / 255.0)


def test_generate_defaults_survive_partial_flags():
    """A flag inside policy/scene keeps generate's own defaults (random policy, train objects):
    draccus rebuilds nested configs from their class when one of their fields is given."""
    import draccus

    from grasp_mars.cli.generate import GenerateConfig

    cfg = draccus.parse(
        config_class=GenerateConfig, args=["--policy.random.pick=depth", "--scene.layout=packed"]
    )
    assert (cfg.policy.type, cfg.policy.random.pick) == ("random", "depth")
    assert (cfg.scene.objects, cfg.scene.layout) == ("train", "packed")


def test_a_moved_dataset_run_resumes(reference, tmp_path, capsys):
    """A run copied elsewhere under another name passes the resume check (its location and
    default repo id are not part of its identity) and keeps its repo id."""
    import shutil

    from grasp_mars.data import writer

    moved = tmp_path / "elsewhere" / "renamed"
    shutil.copytree(reference, moved)
    assert run_generate(moved, "--rounds=3", "--resume=true") == 0
    assert "already complete" in capsys.readouterr().out
    saved = json.loads((moved / writer.CONFIG_FILE).read_text())["config"]
    assert saved["repo_id"] == f"grasp_mars/{reference.name}"
    assert run_generate(moved, "--rounds=4", "--resume=true") == 2
    assert "differs in: rounds" in capsys.readouterr().err


def test_the_merge_reads_episode_metadata_as_lerobot_does(reference):
    """The merge's fast reader of a dataset's episodes (pyarrow, no Arrow cache) gives lerobot's
    load_episodes table: same columns, same values."""
    from lerobot.datasets.utils import load_episodes

    from grasp_mars.data.writer import _load_episodes_without_stats

    ours, theirs = _load_episodes_without_stats(reference), load_episodes(reference)
    assert ours.column_names == theirs.column_names
    assert "data/chunk_index" in ours.column_names
    assert not any(c.startswith("stats/") for c in ours.column_names)
    assert ours.to_dict() == theirs.to_dict()


def test_observation_state_is_the_robots_own_state(reference):
    """observation.state (5,) is the hand position, its yaw and the gripper's width, frame by
    frame: the width is the open 8.9 cm at fresh frames of the fixed protocol, and narrower where
    a frame follows a close; the yaw is the hand's (canonical, the action's at the frame before,
    once the hand has turned); the privileged poses are privileged.objects."""
    from grasp_mars.cell import gripper_width_m
    from grasp_mars.constants import GRIPPER_MAX_OPENING_M
    from grasp_mars.control.action_space import canonical_yaw, normalised_to_yaw

    t = data_table(reference).to_pydict()
    state = np.array(t[F.STATE], dtype=np.float64)
    ee = np.array(t[F.EE_POS], dtype=np.float64)
    closure = np.array(t[F.GRIPPER], dtype=np.float64).ravel()
    wp = np.array(t[F.WAYPOINT_INDEX]).ravel()
    assert state.shape == (len(wp), 5)
    assert np.allclose(state[:, :3], ee, atol=1e-6)
    assert np.allclose(state[:, 4], [gripper_width_m(c) for c in closure], atol=1e-6)
    assert np.allclose(state[wp == 0, 4], GRIPPER_MAX_OPENING_M, atol=1e-3)
    assert state[wp == 9, 4].max() < GRIPPER_MAX_OPENING_M - 0.01  # closed after waypoint 7
    action = np.array(t[F.ACTION], dtype=np.float64)
    yaw = np.abs(np.asarray(canonical_yaw(state[1:, 3] - normalised_to_yaw(action[:-1, 3]))))
    assert np.all(np.abs(state[:, 3]) <= np.pi / 2 + 1e-6)
    assert np.median(yaw[wp[1:] > 3]) < 0.02  # the hand holds the plan's yaw once turned
    assert np.array(t[F.OBJECTS]).shape[1] == 48


def test_a_mixed_interval_dataset_records_each_frames_interval(tmp_path):
    """--interval.mix draws one interval per round: the per-round stats name it, every frame
    records how many waypoints its sequence ran (16 under fixed16; 1..4 under random4), and the
    same seed gives the same dataset."""
    mix = "--interval.mix=[fixed16,random4]"
    out = tmp_path / "mixed"
    assert run_generate(out, "--rounds=4", mix) == 0
    rows = json.loads((out / "generate_stats.json").read_text())["per_round"]
    kinds = [r["interval"] for r in rows]
    assert set(kinds) == {"fixed16", "random4"}
    t = data_table(out).to_pydict()
    ep = np.array(t["episode_index"])
    interval = np.array(t[F.INTERVAL]).ravel()
    for e, kind in enumerate(kinds):
        if kind == "fixed16":
            assert np.all(interval[ep == e] == 16)
        else:
            assert interval[ep == e].max() <= 4 and interval[ep == e].min() >= 1
    again = tmp_path / "again"
    assert run_generate(again, "--rounds=4", mix) == 0
    assert data_table(again).equals(data_table(out))
