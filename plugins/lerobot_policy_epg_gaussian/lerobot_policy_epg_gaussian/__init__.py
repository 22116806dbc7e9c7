"""LeRobot plugin entry: importing it registers `--policy.type=epg_gaussian` and `--env.type=epg_door`."""

import epg_lerobot.envs.lerobot_env  # noqa: F401
import epg_lerobot.policies.epg_gaussian  # noqa: F401
