"""The paper's image policy as a LeRobot policy (`--policy.type=epg_gaussian`).

Importing this package registers the config with LeRobot's PreTrainedConfig registry; LeRobot then finds
EPGGaussianPolicy in modeling_epg_gaussian and make_epg_gaussian_pre_post_processors in
processor_epg_gaussian by its naming convention.
"""

from epg_lerobot.policies.epg_gaussian.configuration_epg_gaussian import EPGGaussianConfig

__all__ = ["EPGGaussianConfig"]
