"""Pre/post-processing of epg_gaussian: LeRobot's standard pipelines, normalising with the dataset's stats."""

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig


def make_epg_gaussian_pre_post_processors(
    config: EPGGaussianConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Rename -> batch -> device -> normalise (images and state: mean/std); actions pass through unchanged."""
    return make_default_pre_post_processors(config, dataset_stats)
