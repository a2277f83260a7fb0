"""LeRobot base classes for grasp_mars's learned models and policies.

Every learned model (the MARS VAE, the TD3-BC family) is a lerobot ``PreTrainedConfig`` /
``PreTrainedPolicy`` pair, so it saves and loads like any LeRobot policy (``config.json`` +
``model.safetensors``, ``--policy.type=...`` on the command line). This module:

* redeclares lerobot's base config fields with help text (our ``--help`` explains every
  field) and offline defaults (``push_to_hub=False``);
* implements the abstract hooks our models do not use (delta indices, schedulers);
* makes :meth:`GraspMarsPolicy.from_pretrained` strict and one-line: a folder of the wrong
  type, a missing file or a missing tensor raises ``ValueError`` naming the problem, never a
  half-initialised model (lerobot's default only logs missing keys).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import NormalizationMode, PolicyFeature
from lerobot.optim.optimizers import AdamConfig
from lerobot.policies.pretrained import PreTrainedPolicy
from safetensors import SafetensorError
from safetensors.torch import load_file

from grasp_mars.io import first_line
from grasp_mars.policies.processors import identity_map

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"


@dataclass
class GraspMarsPolicyConfig(PreTrainedConfig):
    """Fields every grasp_mars model shares (lerobot's, documented here)."""

    _choice_registry: ClassVar[dict[str, Any]] = {}
    """Our own --policy.type registry (lerobot's holds its own policies too)."""

    n_obs_steps: int = 1
    """Observations per decision (always 1 here; kept for lerobot compatibility)."""
    input_features: dict[str, PolicyFeature] | None = field(default_factory=dict)
    """Filled from the dataset when training (lerobot bookkeeping)."""
    output_features: dict[str, PolicyFeature] | None = field(default_factory=dict)
    """Filled from the dataset when training (lerobot bookkeeping)."""
    device: str | None = "cpu"
    """Torch device, cpu or cuda (falls back to what is available)."""
    use_amp: bool = False
    """Automatic mixed precision (unused, our models are small)."""
    use_peft: bool = False
    """Parameter-efficient fine-tuning (unused)."""
    push_to_hub: bool = False
    """Never pushed, everything is offline."""
    repo_id: str | None = None
    """Hub repository id (unused offline)."""
    private: bool | None = None
    """Hub visibility (unused offline)."""
    tags: list[str] | None = None
    """Hub tags (unused offline)."""
    license: str | None = None
    """Hub license (unused offline)."""
    pretrained_path: Path | None = None
    """Folder this config was loaded from (set by from_pretrained)."""
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=identity_map)
    """How lerobot's processors normalise each kind of feature, IDENTITY for every kind (the
    model keeps its own statistics in its weights)."""

    @property
    def observation_delta_indices(self) -> None:
        """None: a view's frame holds s' itself (:mod:`grasp_mars.data.chunk_view`)."""
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=getattr(self, "optimizer_lr", 1e-3), grad_clip_norm=0.0)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        return None


def register_policy(name: str):
    """Register a config class as ``--policy.type=name`` for our commands and for lerobot's
    ``PreTrainedConfig.from_pretrained``."""

    def wrap(cls):
        GraspMarsPolicyConfig.register_subclass(name, cls)
        PreTrainedConfig.register_subclass(name, cls)
        return cls

    return wrap


def policy_type_of(path: str | Path) -> str:
    """The ``type`` recorded in a pretrained folder's config.json; ValueError if there is none."""
    cfg = Path(path) / CONFIG_FILE
    if not cfg.is_file():
        raise ValueError(f"{path} is not a pretrained policy folder (no {CONFIG_FILE})")
    try:
        kind = json.loads(cfg.read_text()).get("type")
    except json.JSONDecodeError as e:
        raise ValueError(f"{cfg} is not valid JSON ({e})") from None
    if not kind:
        raise ValueError(f"{cfg} has no policy type")
    return kind


def load_config(path: str | Path) -> GraspMarsPolicyConfig:
    """A pretrained folder's config.json as its config class; ValueError naming the file and the
    field when it has an unknown field or a value of the wrong type."""
    path = Path(path)
    try:
        config = GraspMarsPolicyConfig.from_pretrained(path, local_files_only=True)
    except Exception as e:  # draccus raises its own (and argparse's) error types
        lines = [x for x in str(e).strip().splitlines() if x.strip()]
        msg = lines[-1].strip() if lines else type(e).__name__
        raise ValueError(f"{path / CONFIG_FILE} is not a valid config ({msg[:160]})") from None
    config.pretrained_path = path
    return config


class GraspMarsPolicy(PreTrainedPolicy):
    """A lerobot policy whose loading is strict (see the module docstring)."""

    config_class = GraspMarsPolicyConfig
    name = "grasp_mars_base"

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path, *, config=None, strict: bool = True, **kw):
        path = Path(pretrained_name_or_path)
        kind = policy_type_of(path)
        known = GraspMarsPolicyConfig.get_known_choices()
        expected = cls.config_class.get_choice_name(cls.config_class)
        if kind not in known or not issubclass(known[kind], cls.config_class):
            raise ValueError(f"{path} holds a {kind!r} policy, expected {expected!r}")
        weights = path / WEIGHTS_FILE
        if not weights.is_file():
            raise ValueError(f"{path} has no {WEIGHTS_FILE}")
        from grasp_mars.policies.processors import check_processor_steps

        check_processor_steps(path, required=False)  # before lerobot's commands build them
        if config is None:
            config = load_config(path)
        try:
            instance = cls(config, **kw)
        except (SafetensorError, OSError, KeyError, TypeError, RuntimeError) as e:
            raise ValueError(f"{path} cannot be loaded ({first_line(e)})") from None
        try:
            state = load_file(str(weights))
        except (SafetensorError, OSError) as e:
            raise ValueError(f"{weights} cannot be read ({e})") from None
        own = instance.state_dict()
        missing = sorted(set(own) - set(state))
        unexpected = sorted(set(state) - set(own))
        if strict and (missing or unexpected):
            what = (
                f"missing tensors {missing[:4]}"
                if missing
                else f"unexpected tensors {unexpected[:4]}"
            )
            raise ValueError(f"{weights} does not match a {kind!r} policy: {what}")
        bad = [k for k in own if k in state and own[k].shape != state[k].shape]
        if bad:
            raise ValueError(
                f"{weights}: tensor {bad[0]} has shape {tuple(state[bad[0]].shape)}, "
                f"the config implies {tuple(own[bad[0]].shape)}"
            )
        instance.load_state_dict(state, strict=strict)
        instance.to(config.device)
        instance.eval()
        return instance

    def _save_pretrained(self, save_directory: Path) -> None:
        """The config and weights, and the processors lerobot's commands load beside them."""
        from grasp_mars.policies.processors import save_processors

        super()._save_pretrained(save_directory)
        save_processors(self.config, save_directory)

    def get_optim_params(self):
        """What lerobot-train's optimiser steps (every parameter; TD3-BC's actor only)."""
        return self.parameters()

    def reset(self) -> None:
        return None
