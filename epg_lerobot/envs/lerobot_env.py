"""Our envs as a LeRobot EnvConfig, so that `lerobot-eval --env.type=epg_door` runs them: the door, or any
Meta-World v3 task by `--env.task=drawer-open-v3`.

Every scene flag is a flag of the env config (`--env.door_offset 0.05`, `--env.object_offset 0.05`, `--env.jitter 0`, ...).
"""

from dataclasses import dataclass, field

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGE, OBS_STATE

from epg_lerobot.envs.scenario import DOOR_TASK, register_draccus_codecs
from epg_lerobot.envs.task_scenario import SceneFlags
from epg_lerobot.envs.vector import make_vector_env

register_draccus_codecs()


@EnvConfig.register_subclass("epg_door")
@dataclass
class EPGDoorEnvConfig(EnvConfig, SceneFlags):
    task: str = DOOR_TASK
    fps: int = 80
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=lambda: {"action": ACTION, "agent_pos": OBS_STATE, "pixels": OBS_IMAGE})

    def __post_init__(self) -> None:
        SceneFlags.__post_init__(self)
        size = self.image_size
        self.features = {
            "action": PolicyFeature(type=FeatureType.ACTION, shape=(4,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(4,)),
            "pixels": PolicyFeature(type=FeatureType.VISUAL, shape=(size, size, 3)),
        }

    @property
    def gym_kwargs(self) -> dict:
        return {"scenario": self.plain()}

    def create_envs(self, n_envs: int, use_async_envs: bool = False):
        scenario = self.plain().validate()
        workers = n_envs if use_async_envs and n_envs > 1 else 0
        return {"epg_door": {0: make_vector_env([scenario] * n_envs, workers=workers)}}
