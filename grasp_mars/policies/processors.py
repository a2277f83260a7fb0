"""The pre- and post-processors of grasp_mars's policies, as lerobot builds and saves them.

lerobot's commands build a policy's processors with ``make_<type>_pre_post_processors(config,
dataset_stats=...)`` from the ``processor_<x>`` module beside its ``configuration_<x>`` module
(:mod:`grasp_mars.policies.mars.processor_mars`, :mod:`grasp_mars.policies.td3bc.processor_td3bc`),
and load them from a folder's ``policy_preprocessor.json`` / ``policy_postprocessor.json``. They
hold the steps lerobot's commands override (renaming, device, normalisation); the models
normalise their own inputs and outputs (their statistics are in their weights), so every
feature's normalisation is the identity. Every step is one of lerobot's own.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from lerobot.configs.types import FeatureType, NormalizationMode

from grasp_mars.io import read_json_dict

IDENTITY_NORMALIZATION = {
    FeatureType.VISUAL.value: NormalizationMode.IDENTITY,
    FeatureType.STATE.value: NormalizationMode.IDENTITY,
    FeatureType.ENV.value: NormalizationMode.IDENTITY,
    FeatureType.ACTION.value: NormalizationMode.IDENTITY,
}


def identity_map() -> dict[str, NormalizationMode]:
    """A fresh copy of :data:`IDENTITY_NORMALIZATION` (a config's default)."""
    return dict(IDENTITY_NORMALIZATION)


def make_pre_post_processors(config, dataset_stats: dict | None = None) -> tuple[Any, Any]:
    """lerobot's renaming, batching, device and (identity) normalisation steps for ``config``."""
    from lerobot.processor import (
        AddBatchDimensionProcessorStep,
        DeviceProcessorStep,
        NormalizerProcessorStep,
        PolicyProcessorPipeline,
        RenameObservationsProcessorStep,
        UnnormalizerProcessorStep,
    )
    from lerobot.processor.converters import (
        policy_action_to_transition,
        transition_to_policy_action,
    )
    from lerobot.utils.constants import (
        POLICY_POSTPROCESSOR_DEFAULT_NAME,
        POLICY_PREPROCESSOR_DEFAULT_NAME,
    )

    features = {**(config.input_features or {}), **(config.output_features or {})}
    norm_map = {FeatureType(k): v for k, v in config.normalization_mapping.items()}
    pre = PolicyProcessorPipeline(
        steps=[
            RenameObservationsProcessorStep(rename_map={}),
            AddBatchDimensionProcessorStep(),
            DeviceProcessorStep(device=config.device),
            NormalizerProcessorStep(
                features=features, norm_map=norm_map, stats=dataset_stats, device=config.device
            ),
        ],
        name=POLICY_PREPROCESSOR_DEFAULT_NAME,
    )
    post = PolicyProcessorPipeline(
        steps=[
            UnnormalizerProcessorStep(
                features=config.output_features or {}, norm_map=norm_map, stats=dataset_stats
            ),
            DeviceProcessorStep(device="cpu"),
        ],
        name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return pre, post


def save_processors(config, directory: str | Path) -> None:
    """Write ``config``'s processors into a policy folder, as ``lerobot-train`` saves them."""
    pre, post = make_pre_post_processors(config)
    pre.save_pretrained(str(directory))
    post.save_pretrained(str(directory))


PROCESSOR_FILES = ("policy_preprocessor.json", "policy_postprocessor.json")
"""What lerobot-train saves beside the weights: the pre- and post-processor pipelines."""


def check_processor_steps(path: str | Path, required: bool = True) -> None:
    """Refuse a folder whose pre- or post-processor names a step that is not one of lerobot's
    registered processor steps (ValueError naming the file, the step and the class), before
    anything of it is imported or built: lerobot imports whatever ``class`` such a file names,
    so a crafted folder could otherwise run any code. ``required``: a folder without the files
    is refused too (a lerobot-train folder); else it passes (a grasp_mars folder saved before
    its processors were)."""
    import lerobot.processor  # noqa: F401  (registers lerobot's own steps)
    from lerobot.processor.pipeline import ProcessorStepRegistry

    registered = {
        name: cls
        for name, cls in ProcessorStepRegistry._registry.items()
        if cls.__module__.startswith("lerobot.")
    }
    classes = {f"{c.__module__}.{c.__qualname__}" for c in registered.values()}
    for name in PROCESSOR_FILES:
        f = Path(path) / name
        if not f.is_file():
            if not required:
                continue
            raise ValueError(f"{path} has no {name} (not a lerobot-train pretrained_model)")
        steps = read_json_dict(f, "lerobot processor").get("steps")
        if not isinstance(steps, list):
            raise ValueError(f"{f} has no list of steps")
        for i, step in enumerate(steps):
            entry = step if isinstance(step, dict) else {}
            if "registry_name" in entry:  # lerobot looks these up first, "class" unused
                what = entry["registry_name"]
                ok = isinstance(what, str) and what in registered
            else:
                what = entry.get("class")
                ok = isinstance(what, str) and what in classes
            if not ok:
                raise ValueError(
                    f"{f}: step {i} names {what!r}, not one of lerobot's registered processor "
                    "steps; refusing to load the folder"
                )
