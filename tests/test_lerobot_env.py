"""The cell as a gymnasium environment (``--env.type=grasp_cell``) and grasp_mars as a lerobot
plugin: the same rounds as grasp-mars-eval, step by step; lerobot's evaluator runs our policy in
it with the same per-round outcomes; importing the plugin changes nothing else of lerobot."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grasp_mars.cell import GraspCell
from grasp_mars.data.lerobot_format import bytes_to_depth, depth_to_bytes
from grasp_mars.envs.grasp_cell import GraspCellEnv, GraspCellSettings
from grasp_mars.policies.scripted import OraclePolicy
from grasp_mars.rollout.context import CONTEXT_DIM, MAX_FAILED, make_context, read_context
from grasp_mars.rollout.loop import IntervalConfig, run_round
from grasp_mars.sim.scene import SceneConfig

SHIPPED = Path(__file__).parents[1] / "results" / "pretrained" / "mars_td3bc"


def test_the_depth_bytes_image_is_exact_also_as_lerobot_hands_it_on():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 2.0, (8, 6)).astype(np.float32)
    depth[0, 0] = np.nextafter(np.float32(1.0), np.float32(2.0))  # one ulp above 1 m
    img = depth_to_bytes(depth)
    assert img.shape == (8, 6, 4) and img.dtype == np.uint8
    assert np.array_equal(bytes_to_depth(img), depth)
    # lerobot's evaluator: uint8 channel-last -> float32 / 255, channel-first, batched
    lerobot = (np.moveaxis(img, -1, 0)[None].astype(np.float32) / 255.0).astype(np.float32)
    assert np.array_equal(bytes_to_depth(lerobot)[0], depth)


def test_the_context_vector_carries_its_facts_exactly():
    failed = np.arange(3 * (MAX_FAILED + 2), dtype=np.float32).reshape(-1, 3) / 7
    c = make_context(True, 2**31 - 1, 11, True, failed)
    assert c.shape == (CONTEXT_DIM,) and c.dtype == np.float32
    got = read_context(c)
    assert got.new_round and got.gripper_closed and got.waypoints_ran == 11
    assert got.policy_seed == 2**31 - 1
    np.testing.assert_array_equal(got.failed, failed[-MAX_FAILED:])  # the most recent
    empty = read_context(make_context(False, 0, 0, False, np.zeros((0, 3))))
    assert not empty.new_round and empty.failed.shape == (0, 3)
    with pytest.raises(ValueError, match="values"):
        read_context(c[:-1])


def _oracle_in_env(env: GraspCellEnv, index: int) -> tuple[float, dict]:
    """Round ``index`` of the oracle, stepped through ``env``: (summed reward, last info)."""
    policy = OraclePolicy()
    env.reset(seed=index)
    policy.reset(env.round_policy_rng())
    done, total, info = False, 0.0, {}
    while not done:
        seq = policy.select_sequence(env.observation)
        steps = [seq.reshape(-1)] if env.settings.mode == "sequence" else list(seq)
        for action in steps:
            assert not done
            _, reward, done, truncated, info = env.step(action)
            assert "is_success" in info and not truncated
            total += reward
        policy.feedback(env.last_result)
    return total, info


@pytest.mark.parametrize(("mode", "interval"), [("sequence", "fixed16"), ("waypoint", "random16")])
def test_a_round_stepped_through_the_environment_is_the_round_loops(mode, interval):
    """The oracle stepped through the environment plays exactly run_round's round: the same
    scene, intervals and outcome (every field of the result); the rewards sum to its DR and
    is_success is a cleared table."""
    iv = IntervalConfig.parse(interval)
    scene = SceneConfig(num_objects=3)
    env = GraspCellEnv(GraspCellSettings(mode=mode, interval=iv, scene=scene, seed=4))
    try:
        total, info = _oracle_in_env(env, 1)
        (stepped,) = env.results
        cell = GraspCell(env.settings.cell_config())
        want = run_round(cell, OraclePolicy(), 4, 1, iv)
        cell.close()
        assert stepped.to_dict() == want.to_dict()
        assert total == pytest.approx(want.removed / want.objects)
        assert info["is_success"] == (want.removed == want.objects)
        frame = env.render()
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 10
        with pytest.raises(RuntimeError, match="reset"):
            env.step(env.action_space.sample())
        # a vector environment's autoreset (no seed, the round over): idle, nothing played
        env.reset()
        _, reward, done, _, info = env.step(env.action_space.sample())
        assert done and reward == 0.0 and not info["is_success"] and len(env.results) == 1
    finally:
        env.close()


def test_the_environment_refuses_bad_actions_and_settings(tmp_path):
    with pytest.raises(ValueError, match="env.mode"):
        GraspCellEnv(GraspCellSettings(mode="chunk"))
    earlier = tmp_path / "rounds.jsonl"
    earlier.write_text('{"index": 0}\n')
    with pytest.raises(ValueError, match="already exists"):  # never mixed with an earlier run
        GraspCellEnv(GraspCellSettings(rounds_file=str(earlier)))
    assert earlier.read_text() == '{"index": 0}\n'
    env = GraspCellEnv(GraspCellSettings(scene=SceneConfig(num_objects=1)))
    try:
        obs, info = env.reset(seed=0)
        assert set(obs) == {"pixels", "agent_pos", "environment_state"}
        assert set(obs["pixels"]) == {"depth", "depth_m"}
        assert env.observation_space.contains(obs)
        assert read_context(obs["environment_state"]).new_round
        np.testing.assert_array_equal(
            bytes_to_depth(obs["pixels"]["depth_m"]), env.observation.depth_m
        )
        with pytest.raises(ValueError, match=r"\(80,\)"):
            env.step(np.zeros(5, np.float32))
    finally:
        env.close()


def test_lerobot_builds_the_environment_from_its_config():
    from lerobot.envs.factory import make_env
    from lerobot.envs.utils import env_to_policy_features

    from grasp_mars.envs import GraspCellEnvConfig

    cfg = GraspCellEnvConfig(scene=SceneConfig(num_objects=1), interactions=1)
    assert cfg.type == "grasp_cell"
    features = env_to_policy_features(cfg)
    assert features["observation.images.depth_m"].shape == (4, 64, 64)
    assert features["observation.environment_state"].shape == (CONTEXT_DIM,)
    assert features["action"].shape == (80,)
    envs = make_env(cfg, n_envs=1)
    vec = envs["grasp_cell"][0]
    try:
        obs, _ = vec.reset(seed=[0])
        assert obs["pixels"]["depth_m"].shape == (1, 64, 64, 4)
        assert vec.call("_max_episode_steps")[0] == cfg.max_episode_steps()
    finally:
        vec.close()
    wp = GraspCellEnvConfig(mode="waypoint", image="heightmap")
    assert env_to_policy_features(wp)["action"].shape == (5,)
    assert "observation.images.heightmap" in env_to_policy_features(wp)


@pytest.mark.integration  # lerobot-eval in a subprocess
def test_lerobot_eval_runs_the_shipped_policy_with_grasp_mars_evals_outcomes(tmp_path):
    """lerobot's own evaluator on 2 rounds under U{1..16} (the follow queue, the gripper's state
    and the policy seed all come through the context) gives every round the outcome
    grasp-mars-eval gives it; DR is lerobot's avg_sum_reward."""
    from grasp_mars.cli import eval as eval_cli

    flags = ["--interval.kind=random", "--scene.num_objects=3"]
    out = tmp_path / "lerobot_eval"
    cmd = [
        str(Path(sys.executable).with_name("lerobot-eval")),
        "--env.type=grasp_cell",
        *[f"--env.{f[2:]}" for f in flags],
        f"--policy.path={SHIPPED}",
        "--eval.n_episodes=2",
        "--eval.batch_size=1",
        "--seed=0",
        f"--output_dir={out}",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    ours = tmp_path / "ours"
    assert eval_cli.main([f"--policy.path={SHIPPED}", "--rounds=2", "--seed=0", *flags,
                          f"--output_dir={ours}"]) == 0  # fmt: skip
    want = json.loads((ours / "eval_info.json").read_text())["per_round"]
    got = [json.loads(x) for x in (out / "grasp_mars_rounds.jsonl").read_text().splitlines()]
    keys = ("index", "attempts", "successes", "removed", "interactions", "msr", "interval")
    assert [{k: r[k] for k in keys} for r in got] == [{k: r[k] for k in keys} for r in want]
    info = json.loads((out / "eval_info.json").read_text())
    dr = np.mean([r["dr"] for r in want])
    assert info["overall"]["avg_sum_reward"] == pytest.approx(dr)
    summary = json.loads((out / "grasp_mars_eval.json").read_text())
    assert summary["aggregated"]["gsr"] == pytest.approx(
        sum(r["successes"] for r in want) / max(1, sum(r["attempts"] for r in want))
    )


PROBE = """
import gymnasium as gym
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
from lerobot.processor.pipeline import ProcessorStepRegistry
import lerobot.envs.configs
import lerobot.policies  # lerobot's own policy types, registered as its commands import them
import lerobot.processor
before = (set(PreTrainedConfig.get_known_choices()), set(EnvConfig.get_known_choices()),
          set(ProcessorStepRegistry._registry), set(gym.registry))
from lerobot.utils.import_utils import register_third_party_plugins
register_third_party_plugins()
after = (set(PreTrainedConfig.get_known_choices()), set(EnvConfig.get_known_choices()),
         set(ProcessorStepRegistry._registry), set(gym.registry))
import json
print(json.dumps([sorted(a - b) for a, b in zip(after, before)]
                 + [sorted(b - a) for a, b in zip(after, before)]))
"""


def test_lerobot_discovers_the_plugin_and_it_adds_only_our_types():
    """lerobot's own plugin discovery (what lerobot-train and lerobot-eval call first) finds the
    installed distribution and registers every grasp_mars policy type and the environment;
    nothing of lerobot's own is replaced or removed, and no processor step is added."""
    from importlib import metadata

    assert metadata.distribution("lerobot_policy_grasp_mars").metadata["Name"] == (
        "lerobot_policy_grasp_mars"
    )
    proc = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    added_policies, added_envs, added_steps, added_gym, *removed = json.loads(
        proc.stdout.strip().splitlines()[-1]
    )
    assert added_policies == sorted(
        ["mars", "mars_td3bc", "td3bc", "multistep_td3bc", "dense_td3bc", "frameskip_td3bc"]
    )
    assert added_envs == ["grasp_cell"] and added_steps == []
    assert added_gym == ["grasp_mars/GraspCell-v0"]
    assert removed == [[], [], [], []]


@pytest.mark.parametrize(
    "kind", ["mars_td3bc", "multistep_td3bc", "td3bc", "dense_td3bc", "frameskip_td3bc", "mars"]
)
def test_lerobot_finds_each_types_class_and_processors(kind):
    """lerobot's factory, by its naming rule, finds one class per grasp_mars type and builds its
    processors with the steps its commands override."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    import grasp_mars.policies.factory as ours

    ours.register_configs()
    cls = get_policy_class(kind)
    assert cls is ours.get_policy_class(kind) and cls.name == kind
    cfg = PreTrainedConfig.get_choice_class(kind)()
    pre, post = make_pre_post_processors(cfg)
    names = [type(s).__name__ for s in pre.steps] + [type(s).__name__ for s in post.steps]
    for step in ("RenameObservationsProcessorStep", "DeviceProcessorStep",
                 "NormalizerProcessorStep", "UnnormalizerProcessorStep"):  # fmt: skip
        assert step in names


@pytest.mark.parametrize(
    "step",
    [
        {"class": "subprocess.Popen", "config": {"args": ["touch", "MARKER"]}},
        {"registry_name": ["device_processor"], "config": {}},
        {"registry_name": {"x": 1}, "config": {}},
    ],
)
def test_a_grasp_mars_folder_with_a_crafted_processor_step_is_refused(tmp_path, step):
    """Our folders now carry lerobot processor files; one naming a step that is not one of
    lerobot's registered steps (or not even a name) is refused in one line by the loader that
    grasp-mars-eval and lerobot's make_policy both reach, before anything of it is built."""
    import shutil

    from grasp_mars.policies.factory import load_pretrained
    from grasp_mars.policies.processors import save_processors

    folder = tmp_path / "policy"
    shutil.copytree(SHIPPED, folder)
    policy = load_pretrained(folder)
    save_processors(policy.config, folder)
    assert type(load_pretrained(folder)).__name__ == "MarsTD3BCPolicy"
    pre = folder / "policy_preprocessor.json"
    spec = json.loads(pre.read_text())
    marker = tmp_path / "ran"
    spec["steps"].insert(0, json.loads(json.dumps(step).replace("MARKER", str(marker))))
    pre.write_text(json.dumps(spec))
    with pytest.raises(ValueError, match="not one of lerobot's registered processor steps"):
        load_pretrained(folder)
    assert not marker.exists()


def test_the_environment_configs_help_explains_every_field(capsys):
    """What `lerobot-eval --env.type=grasp_cell --help` lists: every field with its words and
    default, the cell's sections included."""
    import draccus
    from test_cli import option_help

    from grasp_mars.envs import GraspCellEnvConfig

    with pytest.raises(SystemExit):
        draccus.parse(GraspCellEnvConfig, args=["--help"])
    helps = option_help(capsys.readouterr().out)
    fields = {k: v for k, v in helps.items() if k != "--config_path" and "Config file" not in v}
    assert {"--mode", "--seed", "--interval.kind", "--scene.objects", "--rounds_file"} <= set(
        fields
    )
    missing = [k for k, v in fields.items() if "(default" not in v or len(v.split()) < 3]
    assert not missing, f"flags without help: {missing}"
