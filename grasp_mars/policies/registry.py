"""The one table of learned policy types: ``--policy.type`` -> its model class and its trainer,
and which types are the paper's baselines. Every list of types (what ``grasp-mars-train``
trains, what ``grasp-mars-eval --policy.path`` runs, the demo's and the report's baselines) is
derived from it. Classes are imported on first use (the scripted policies need no torch model).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from grasp_mars.io import UserError


@dataclass(frozen=True)
class PolicyEntry:
    model: str
    """``module:Class`` of the lerobot PreTrainedPolicy."""
    trainer: str
    """``module:Class`` of its trainer (the interface of :mod:`grasp_mars.training.loop`)."""
    acts: bool = True
    """A policy the evaluator can run (MARS alone is an action decoder, not a policy)."""
    baseline: bool = False
    """One of the paper's TD3-BC baselines (trained next to mars_td3bc in demo and reproduce)."""


_TD3BC = PolicyEntry(
    "grasp_mars.policies.td3bc.modeling_td3bc:TD3BCPolicy",
    "grasp_mars.policies.td3bc.training:TD3BCTrainer",
)

POLICIES: dict[str, PolicyEntry] = {
    "mars": PolicyEntry(
        "grasp_mars.policies.mars.modeling_mars:MarsPolicy",
        "grasp_mars.policies.mars.training:MarsTrainer",
        acts=False,
    ),
    "mars_td3bc": _TD3BC,
    "td3bc": PolicyEntry(_TD3BC.model, _TD3BC.trainer, baseline=True),
    "multistep_td3bc": PolicyEntry(_TD3BC.model, _TD3BC.trainer, baseline=True),
    "dense_td3bc": PolicyEntry(_TD3BC.model, _TD3BC.trainer, baseline=True),
    "frameskip_td3bc": PolicyEntry(_TD3BC.model, _TD3BC.trainer, baseline=True),
}

TRAINABLE = tuple(POLICIES)
BASELINES = tuple(k for k, e in POLICIES.items() if e.baseline)
TD3BC_TYPES = tuple(k for k, e in POLICIES.items() if e.model == _TD3BC.model)


def _load(target: str):
    mod, cls = target.split(":")
    return getattr(importlib.import_module(mod), cls)


def _entry(kind: str) -> PolicyEntry:
    if kind not in POLICIES:
        raise UserError(f"--policy.type={kind} is not a grasp_mars model; one of {list(POLICIES)}")
    return POLICIES[kind]


def model_class(kind: str):
    return _load(_entry(kind).model)


def trainer_class(kind: str):
    return _load(_entry(kind).trainer)


def register_all() -> None:
    """Import every config module, so ``--policy.type=...`` knows every type."""
    import grasp_mars.policies.mars  # noqa: F401
    import grasp_mars.policies.td3bc  # noqa: F401
