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

IDENTITY_NORMALIZATION = {
    FeatureType.VISUAL.value: NormalizationMode.IDENTITY,
    FeatureType.STATE.value: NormalizationMode.IDENTITY,
    FeatureType.ENV.value: NormalizationMode.IDENTITY,
    FeatureType.ACTION.value: NormalizationMode.IDENTITY,
}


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
