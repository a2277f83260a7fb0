"""lerobot's own chunking policies (ACT, Diffusion Policy) in the round runner:
``grasp-mars-eval --policy.path=OUT/checkpoints/last/pretrained_model``.

The folder is what ``lerobot-train`` saves (``config.json``, ``model.safetensors`` and its
pre/post-processors, which hold the dataset's normalisation), trained on a dataset from
``grasp-mars-export-lerobot``. At each fresh observation the policy gets what that export
gave it: the depth image or the heightmap, as its inputs name
(:func:`grasp_mars.data.lerobot_format.observation_image`), and the hand position and gripper
closure. Its action queue is cleared and lerobot's own inference step
(``lerobot.utils.control_utils.predict_action``: the pre-processor, ``select_action``, the
post-processor) is called 16 times on that one observation: the policy's chunk, 16 waypoints,
executed as one sequence, its gripper commands included (a folder trained on hand targets alone
follows the 4-phase sequence's gripper commands).
A policy with fewer than 16 action steps plans again from the same (stale) observation, as it
would on a robot whose camera has not reported since.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_mars.constants import (
    ACTION_DIM,
    FIXED_WRIST_ACTION_DIM,
    FIXED_WRIST_STATE_INDEX,
    HAND_DIM,
    HORIZON,
    YAW_INDEX,
)
from grasp_mars.control.action_space import full_action
from grasp_mars.data import features as F
from grasp_mars.data.lerobot_format import (
    EXPORT_FILE,
    IMAGE_STATE,
    IMAGES,
    image_state,
    observation_image,
)
from grasp_mars.io import UserError, read_json_dict
from grasp_mars.policies.processors import check_processor_steps


def lerobot_model(cfg, path: str | Path):
    """The policy of a lerobot ``pretrained_model`` folder (``cfg``: its config), on the CPU,
    for inference."""
    from lerobot.policies.factory import get_policy_class

    cfg.device = "cpu"
    return get_policy_class(cfg.type).from_pretrained(str(path), config=cfg).eval()


class LerobotChunkPolicy:
    """A lerobot-trained ACT or Diffusion Policy folder as a sequence policy."""

    def __init__(self, path: str | Path):
        import torch
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import make_pre_post_processors

        check_processor_steps(path)  # before lerobot reads a step of it
        self.path = Path(path)
        cfg = PreTrainedConfig.from_pretrained(str(path))
        views = [k for k, key in IMAGES.items() if key in cfg.input_features]
        if len(views) != 1:
            raise ValueError(
                f"{path} was not trained on a grasp-mars-export-lerobot dataset (its inputs "
                f"{sorted(cfg.input_features)} hold not one of {sorted(IMAGES.values())})"
            )
        self.view = views[0]
        action = cfg.output_features.get("action")
        widths = ((ACTION_DIM,), (FIXED_WRIST_ACTION_DIM,), (HAND_DIM,))
        if action is None or tuple(action.shape) not in widths:
            raise ValueError(
                f"{path}: its action is not a ({ACTION_DIM},) hand target, yaw and gripper "
                f"command (nor a fixed wrist's ({FIXED_WRIST_ACTION_DIM},))"
            )
        self.policy = lerobot_model(cfg, path)
        self.config = cfg
        self.device = torch.device("cpu")
        self.pre, self.post = make_pre_post_processors(cfg, pretrained_path=str(path))
        self.name = cfg.type
        self.observe_every: int | None = None

    def trained_camera(self):
        """The camera of the images it was trained on: lerobot-train's ``train_config.json``
        names the exported dataset, whose export record names the camera (or the source
        dataset, for an export that predates the record); None when neither is found."""
        from grasp_mars.data.loading import dataset_camera
        from grasp_mars.geometry import camera_from_dict

        train = self.path / "train_config.json"
        try:
            root = Path(read_json_dict(train)["dataset"]["root"])
            stats = read_json_dict(root / EXPORT_FILE)["stats"]
        except (UserError, ValueError, KeyError, TypeError):  # not recorded, or moved
            return None
        if stats.get("camera") is not None:
            return camera_from_dict(stats["camera"], root / EXPORT_FILE)
        source = stats.get("source")
        return dataset_camera(source) if source and Path(source).is_dir() else None

    def use_camera(self, camera) -> None:
        """Refuse a camera other than the one its training images came from, when recorded."""
        from grasp_mars.geometry import check_camera

        trained = self.trained_camera()
        if trained is not None:
            check_camera(camera, trained)

    def reset(self, rng: np.random.Generator) -> None:
        import torch

        # Diffusion Policy samples its noise from torch's generator: seeded by the round
        torch.manual_seed(int(rng.integers(2**31)))

    def select_sequence(self, obs) -> np.ndarray:
        from lerobot.utils.control_utils import predict_action

        observation = {
            IMAGES[self.view]: observation_image(self.view, obs.depth_m),
            IMAGE_STATE: image_state(obs.tcp_world_m, obs.state[YAW_INDEX], obs.gripper_closure),
        }
        trained = self.config.input_features.get(IMAGE_STATE)
        if trained is not None and tuple(trained.shape) == (len(FIXED_WRIST_STATE_INDEX),):
            # exported before the wrist turned: the state without the yaw
            observation[IMAGE_STATE] = observation[IMAGE_STATE][list(FIXED_WRIST_STATE_INDEX)]
        if IMAGE_STATE not in self.config.input_features:
            observation.pop(IMAGE_STATE)
        self.policy.reset()  # a fresh observation: the old chunk is gone
        seq = [
            predict_action(
                observation,
                self.policy,
                self.device,
                self.pre,
                self.post,
                use_amp=False,
                task=F.TASK,
                robot_type=F.ROBOT_TYPE,
            )
            .reshape(-1)
            .numpy()
            for _ in range(HORIZON)
        ]
        seq = np.clip(np.stack(seq), -1.0, 1.0).astype(np.float32)
        return full_action(seq)
