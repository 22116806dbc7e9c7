"""Run logs in MCAP with Foxglove's published schemas, self-contained and readable after a crash.

One file per run:
    metadata   "epg_lerobot"            format, run config and scenario (JSON strings)
    attachment "scene_geometry.safetensors"  visual geoms and low-poly meshes: all a viewer needs to draw the scene
    /scene/transforms  foxglove.FrameTransforms   every body's world pose, one message per step
    /camera/image      foxglove.RawImage          the policy camera (rgb8), one per step
    /scene/entities    foxglove.SceneUpdate       once, at time 0: an entity per body with its shapes (for Foxglove)
    /step              JSON                       episode, t, action, reward, success
    /episode           JSON                       written after an episode's steps: its identity and outcome
    /metrics           JSON                       one row per generation (what metrics.jsonl holds)
An episode counts as complete once its /episode message is in the file, so a log cut short mid-episode
still replays every episode before the cut. Times are a virtual clock: 1/fps per step, 1 s between episodes.

Poses are not shipped back from the env workers: the writer replays each episode's actions from its seed
in a physics-only env in this process (the door env is deterministic), which reproduces mjData exactly.
"""

from epg_lerobot.runlog.reader import RunLog, RunLogError, read_run_log
from epg_lerobot.runlog.writer import RunLogWriter

__all__ = ["RunLog", "RunLogError", "RunLogWriter", "read_run_log"]
