"""Door scenarios, the Meta-World door env, vector envs and the LeRobot EnvConfig."""

from epg_lerobot.envs.scenario import DoorScenario, Offset, ScenarioError

__all__ = ["DoorScenario", "Offset", "ScenarioError"]
