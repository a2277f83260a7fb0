"""The grasping cell as a gymnasium environment, for lerobot's own evaluator (``lerobot-eval``)
and anyone who steps an environment: ``--env.type=grasp_cell``.

    lerobot-eval --env.type=grasp_cell --env.discover_packages_path=lerobot_policy_grasp_mars \\
        --policy.path=results/pretrained/mars_td3bc --eval.n_episodes=2 --eval.batch_size=1

One episode is one grasp round; ``reset(seed=k)`` starts round ``k`` of the evaluation seed
(``--env.seed``): the scene, the interval draws and the policy's randomness of round ``k`` of
``grasp-mars-eval --seed=S``, so both evaluators play the same rounds. The round runs through
the same :class:`~grasp_mars.rollout.loop.RoundStepper` as ``grasp-mars-eval``.

Two ways to step it (``--env.mode``):

* ``sequence`` (grasp_mars's sequence policies): one step is one interaction. The action is the
  whole ``(16, 5)`` normalised sequence, flattened to ``(80,)``, cut by the interval; the next
  observation is the next fresh one.
* ``waypoint`` (lerobot's chunking policies, ACT and Diffusion Policy trained on a
  ``grasp-mars-export-lerobot`` dataset): one step is one waypoint ``(5,)``. Every 16 steps make
  one sequence, run as one interaction (cut by the interval), so the 15 steps in between return
  the same, stale, observation: what a robot whose camera has not reported since would see.

Observations (lerobot's evaluator passes only ``pixels`` as uint8 channel-last images,
``agent_pos`` and ``environment_state``):

* ``sequence``: ``pixels.depth`` (``observation.images.depth``, the viewable depth of the export,
  :func:`~grasp_mars.data.lerobot_format.depth_image`), ``pixels.depth_m``
  (``observation.images.depth_m``, the metric depth exactly: each float32's four bytes as four
  channels, :func:`~grasp_mars.data.lerobot_format.depth_to_bytes`), ``agent_pos``
  (``observation.state``, the robot's own state, hand x, y, z, its yaw and the gripper's width)
  and ``environment_state`` (``observation.environment_state``, what the round loop tells a
  stateful policy: :mod:`grasp_mars.rollout.context`).
* ``waypoint``: the export's view, ``pixels.depth`` or ``pixels.heightmap`` (``--env.image``)
  and ``agent_pos`` (the export's state: hand x, y, z, yaw and the gripper's closure).

The reward of a step is the share of the round's objects newly in the box, so an episode's sum
is its declutter rate (lerobot's ``avg_sum_reward`` is DR); ``info["is_success"]`` is a cleared
table (``pc_success``). Each finished round's GSR, DR and MSR (:class:`RoundResult`) go to
``--env.rounds_file`` as one JSON line (a file an earlier run left is refused), and ``close()``
writes the aggregate of every round in it beside it (:data:`SUMMARY_FILE`). A reset without a
seed right after a round ended (a vector environment's autoreset) idles instead of playing a
round nobody counts. ``render()`` is a colour picture of the cell from the camera's viewpoint.
"""

from __future__ import annotations

import copy
import json
import sys
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from grasp_mars.cell import CellConfig, GraspCell, InteractionResult, Observation
from grasp_mars.constants import ACTION_DIM, HORIZON, INTERACTIONS_PER_ROUND, ROBOT_STATE_DIM
from grasp_mars.control.action_space import ActionConfig
from grasp_mars.control.executor import ExecutorConfig
from grasp_mars.geometry import CameraConfig
from grasp_mars.rollout.context import CONTEXT_DIM, GraspMemory, make_context
from grasp_mars.rollout.loop import INTERMITTENT_BUDGET, IntervalConfig, RoundStepper
from grasp_mars.rollout.metrics import RoundResult, aggregate
from grasp_mars.sim.scene import SceneConfig

GYM_ID = "grasp_mars/GraspCell-v0"
_CLAIMED: set[Path] = set()
"""The rounds files this process's environments write (a batch shares one)."""
MODES = ("sequence", "waypoint")
SUMMARY_FILE = "grasp_mars_eval.json"
"""Written beside ``rounds_file`` when the environment closes: every round and the aggregate
(GSR, DR, MSR), as ``grasp-mars-eval``'s ``eval_info.json`` holds them."""


@dataclass
class GraspCellSettings:
    """What the environment plays: the cell, the rounds and how a step is taken (the
    ``grasp_cell`` environment config carries these fields)."""

    mode: str = "sequence"
    """sequence (a step is one interaction; the action is the flat (80,) sequence) | waypoint (a
    step is one waypoint (5,); 16 of them make one interaction: lerobot's ACT and Diffusion
    Policy)."""
    image: str = "depth"
    """The waypoint mode's image, as the policy's export had it. depth | heightmap."""
    seed: int = 0
    """Evaluation seed, whose round k reset(seed=k) plays (as grasp-mars-eval --seed)."""
    scene: SceneConfig = field(default_factory=SceneConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    interactions: int = INTERACTIONS_PER_ROUND
    """Interactions (observations) per round under the protocol."""
    interval: IntervalConfig = field(default_factory=IntervalConfig)
    rounds_file: str | None = None
    """Where every finished round's metrics go, one JSON line each (default
    grasp_mars_rounds.jsonl in lerobot-eval's --output_dir when the command line names one;
    none otherwise)."""
    render_width: int = 320
    """Width of render()'s colour frames (pixels)."""
    render_height: int = 240
    """Height of render()'s colour frames (pixels)."""

    def validate(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"env.mode must be one of {MODES}, got {self.mode!r}")
        if self.image not in ("depth", "heightmap"):
            raise ValueError(f"env.image must be depth or heightmap, got {self.image!r}")
        if self.interactions < 1:
            raise ValueError(f"env.interactions must be >= 1, got {self.interactions}")
        for name in ("render_width", "render_height"):
            if not 16 <= getattr(self, name) <= 4096:
                raise ValueError(f"env.{name} must be in 16..4096, got {getattr(self, name)}")
        self.interval.validate()
        self.camera.validate()

    def cell_config(self) -> CellConfig:
        return CellConfig(
            scene=self.scene,
            camera=self.camera,
            executor=self.executor,
            action=self.action,
            interactions=self.interactions,
        )

    def max_interactions(self) -> int:
        """The most interactions a round can have: the protocol's count, or one waypoint each
        of an intermittent round's budget."""
        budget = self.interval.waypoints or int(INTERMITTENT_BUDGET * self.interactions * HORIZON)
        return max(self.interactions, budget)

    def max_episode_steps(self) -> int:
        per = HORIZON if self.mode == "waypoint" else 1
        return per * self.max_interactions() + per

    def resolved_rounds_file(self) -> Path | None:
        if self.rounds_file:
            return Path(self.rounds_file)
        for arg in sys.argv[1:]:  # lerobot-eval's own output folder, when it was named
            if arg.startswith("--output_dir="):
                return Path(arg.split("=", 1)[1]) / "grasp_mars_rounds.jsonl"
        return None


class GraspCellEnv(gym.Env):
    """Grasp rounds in the cell, one interaction (or one waypoint) per step (module
    docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, settings: GraspCellSettings | None = None, render_mode: str = "rgb_array"):
        self.settings = s = settings or GraspCellSettings()
        s.validate()
        self.render_mode = render_mode
        self.task = self.task_description = (
            "grasp the objects on the table and place them in the box"
        )
        self.cell = GraspCell(s.cell_config())
        self.stepper = RoundStepper(self.cell, s.interval)
        h, w = s.camera.height, s.camera.width
        if s.mode == "sequence":
            pixels = {
                "depth": spaces.Box(0, 255, (h, w, 3), np.uint8),
                "depth_m": spaces.Box(0, 255, (h, w, 4), np.uint8),
            }
            self.observation_space = spaces.Dict(
                {
                    "pixels": spaces.Dict(pixels),
                    "agent_pos": spaces.Box(-np.inf, np.inf, (ROBOT_STATE_DIM,), np.float32),
                    "environment_state": spaces.Box(-np.inf, np.inf, (CONTEXT_DIM,), np.float32),
                }
            )
            self.action_space = spaces.Box(-1.0, 1.0, (HORIZON * ACTION_DIM,), np.float32)
        else:
            from grasp_mars.data.lerobot_format import observation_image

            shape = observation_image(s.image, np.ones((h, w), np.float32)).shape
            self.observation_space = spaces.Dict(
                {
                    "pixels": spaces.Dict({s.image: spaces.Box(0, 255, shape, np.uint8)}),
                    "agent_pos": spaces.Box(-np.inf, np.inf, (ROBOT_STATE_DIM,), np.float32),
                }
            )
            self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        self._next_round = 0
        self._idle = False
        self._done = False
        self._results: list[RoundResult] = []
        self._claim_rounds_file()
        self._obs: Observation | None = None
        self._frame: np.ndarray | None = None

    # ---- gymnasium ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start round ``seed`` of the evaluation seed (the next round's index without one).
        A reset without a seed right after a round ended is a vector environment's autoreset
        (lerobot's evaluator steps every environment of a batch until the last one is done):
        the environment then idles, every step ending at once with no reward, instead of
        playing and recording a round nobody asked for."""
        super().reset(seed=seed)
        if seed is None and self._done:
            self._idle = True
            return self._observation(), {"is_success": False, "round": None}
        self._idle = False
        index = self._next_round if seed is None else int(seed)
        if index < 0:
            raise ValueError(f"a round index (reset's seed) is >= 0, got {index}")
        self._next_round = index + 1
        policy_rng = self.stepper.start(self.settings.seed, index)
        self._policy_rng = copy.deepcopy(policy_rng)
        self._policy_seed = int(policy_rng.integers(2**31))  # what our policies seed from it
        self._last: InteractionResult | None = None
        self._memory = GraspMemory()
        self._ran = 0
        self._new_round = True
        self._waypoints: list[np.ndarray] = []
        self._done = False
        self._observe()
        return self._observation(), {"is_success": False, "round": index}

    def step(self, action):
        if self._idle:
            return self._observation(), 0.0, True, False, {"is_success": False, "reward": 0.0}
        if self._done:
            raise RuntimeError("the round is over: call reset()")
        a = np.clip(np.asarray(action, dtype=np.float32).reshape(-1), -1.0, 1.0)
        if self.settings.mode == "waypoint":
            if a.shape != (ACTION_DIM,):
                raise ValueError(f"a waypoint action is ({ACTION_DIM},), got {a.shape}")
            self._waypoints.append(a)
            if len(self._waypoints) < HORIZON:  # the sequence is not whole yet: nothing ran
                return self._observation(), 0.0, False, False, self._info(0.0)
            seq = np.stack(self._waypoints)
            self._waypoints = []
        else:
            if a.shape != (HORIZON * ACTION_DIM,):
                raise ValueError(
                    f"a sequence action is ({HORIZON * ACTION_DIM},) = 16 x 5, got {a.shape}"
                )
            seq = a.reshape(HORIZON, ACTION_DIM)
        stepper = self.stepper
        res = stepper.execute(self._obs, seq)
        self._last = res
        self._memory.update(res)
        self._ran = int(res.record.valid.sum())
        stepper.record(self._obs, seq, res)
        removed = len(res.removed)
        self._new_round = False
        if stepper.running:
            self._observe()
        else:
            before = stepper.tally.removed
            result = stepper.finish()
            removed += result.removed - before  # what landed in the box as the gripper let go
            self._finish(result)
        objects = max(1, self.cell.objects_at_start)
        reward = removed / objects
        return self._observation(), reward, self._done, False, self._info(reward)

    def render(self) -> np.ndarray:
        if self._frame is None:
            s = self.settings
            robot = self.cell.robot
            robot.set_visible(True)
            try:
                self._frame = self.cell.camera.render_rgb(s.render_width, s.render_height)
            finally:
                robot.set_visible(False)
        return self._frame

    def close(self) -> None:
        """Write the summary of every round in the rounds file (every environment of a batch
        appends its own; the last to close sums them all) and release the simulator."""
        path = self.settings.resolved_rounds_file()
        if path is not None and path.is_file():
            rows = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
            names = {f.name for f in dataclass_fields(RoundResult)}
            rounds = [RoundResult(**{k: v for k, v in r.items() if k in names}) for r in rows]
            rounds.sort(key=lambda r: r.index)
            summary = {
                "per_round": [r.to_dict() for r in rounds],
                "aggregated": aggregate(rounds),
                "settings": {"mode": self.settings.mode, "seed": self.settings.seed},
            }
            (path.parent / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")
        if getattr(self, "cell", None) is not None:
            self.cell.close()
            self.cell = None

    # ---- what a step sees --------------------------------------------------------------
    @property
    def results(self) -> list[RoundResult]:
        """The rounds finished so far."""
        return list(self._results)

    @property
    def observation(self) -> Observation:
        """The last fresh observation in full (privileged: the scripted policies read it)."""
        return self._obs

    @property
    def last_result(self) -> InteractionResult | None:
        """The cell's verdict on the last interaction (what ``grasp-mars-eval`` gives a
        policy's ``feedback``); None before the round's first."""
        return self._last

    def round_policy_rng(self) -> np.random.Generator:
        """A fresh copy of the round's policy generator, what ``grasp-mars-eval`` resets a
        policy with (a Python policy stepping the environment can reset itself with it)."""
        return copy.deepcopy(self._policy_rng)

    def _observe(self) -> None:
        self._obs = self.stepper.observe()
        self._frame = None

    def _claim_rounds_file(self) -> None:
        """Refuse a rounds file an earlier run left (its rounds are never mixed in); the
        environments of one process (a batch) share theirs. Without one, say how to get one."""
        path = self.settings.resolved_rounds_file()
        if path is None:
            if not _CLAIMED:
                print(
                    "grasp_cell: every round's GSR, DR and MSR are written only when "
                    "lerobot-eval's --output_dir (or --env.rounds_file) is given",
                    file=sys.stderr,
                )
            return
        path = path.resolve()
        if path not in _CLAIMED:
            if path.exists():
                raise ValueError(
                    f"{path} already exists: choose another --output_dir or --env.rounds_file "
                    "(the rounds of an earlier run are never mixed with these)"
                )
            _CLAIMED.add(path)

    def _finish(self, result: RoundResult) -> None:
        self._done = True
        self._results.append(result)
        path = self.settings.resolved_rounds_file()
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            with path.open("a") as f:
                f.write(json.dumps(result.to_dict()) + "\n")

    def _info(self, reward: float) -> dict:
        cleared = self._done and self.stepper.tally.removed >= self.cell.objects_at_start
        return {"is_success": bool(cleared), "reward": float(reward)}

    def _observation(self) -> dict:
        from grasp_mars.data.lerobot_format import (
            depth_image,
            depth_to_bytes,
            image_state,
            observation_image,
        )

        obs, s = self._obs, self.settings
        if s.mode == "waypoint":
            return {
                "pixels": {s.image: observation_image(s.image, obs.depth_m)},
                "agent_pos": image_state(obs.tcp_world_m, obs.state[3], obs.gripper_closure).astype(
                    np.float32
                ),
            }
        return {
            "pixels": {"depth": depth_image(obs.depth_m), "depth_m": depth_to_bytes(obs.depth_m)},
            "agent_pos": obs.state.astype(np.float32),
            "environment_state": self._context(),
        }

    def _context(self) -> np.ndarray:
        return make_context(
            self._new_round,
            self._policy_seed,
            self._ran,
            self._obs.gripper_closed,
            self._memory.failed,
        )
