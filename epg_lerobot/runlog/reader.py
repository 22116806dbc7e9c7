"""Reading run logs, also ones cut short by a crash (everything up to the cut that forms whole episodes)."""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.exceptions import InvalidMagic
from mcap.records import Attachment, Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from epg_lerobot.envs.scenario import DoorScenario
from epg_lerobot.envs.task_scenario import TaskScenario
from epg_lerobot.runlog.geometry import geometry_from_bytes
from epg_lerobot.runlog.writer import FORMAT, GEOMETRY_ATTACHMENT

MCAP_MAGIC = b"\x89MCAP0\r\n"


class RunLogError(ValueError):
    """A file that is not an epg-lerobot run log, or too damaged to hold one."""


OFFSET_KEYS = (DoorScenario.offset_key, TaskScenario.offset_key)  # where an episode's door (a task's object) stood


@dataclass
class LoggedEpisode:
    info: dict  # the /episode summary: kind, generation, individual, seed, return, success, length, ...
    times_ns: list[int] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)  # (nbody, 7) xyz + wxyz per step
    images: list[np.ndarray] = field(default_factory=list)
    steps: list[dict] = field(default_factory=list)

    @property
    def label(self) -> str:
        who = self.info["kind"] if self.info.get("individual") is None else f"{self.info['kind']} {self.info['individual']}"
        who += " (parent)" if self.info.get("parent") else ""
        outcome = "success" if self.info["success"] else "fail"
        key = next((k for k in OFFSET_KEYS if k in self.info), None)
        where = f" @ {key.split('_')[0]} " + ",".join(f"{v:+.3f}" for v in self.info[key]) if key else ""
        return f"#{self.info['episode']} gen {self.info['generation']} {who}{where}: return {self.info['return']:.2f} ({outcome})"


@dataclass
class RunLog:
    path: Path
    config: dict
    scenario: dict
    geometry: dict[str, np.ndarray]
    body_names: list[str]
    episodes: list[LoggedEpisode]
    metrics: list[dict]
    truncated: bool


def read_run_log(path: str | Path) -> RunLog:
    path = Path(path)
    if not path.is_file():
        raise RunLogError(f"{path} is not a file")
    meta: dict | None = None
    geometry: dict[str, np.ndarray] | None = None
    channels: dict[int, str] = {}
    steps: dict[int, list[dict]] = {}
    episodes, metrics, truncated = [], [], False
    by_time: dict[int, tuple] = {}
    with path.open("rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise RunLogError(f"{path} is not an MCAP file (it does not start with the MCAP magic bytes)")
        f.seek(0)
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Metadata) and record.name == "epg_lerobot":
                    meta = dict(record.metadata)
                elif isinstance(record, Attachment) and record.name == GEOMETRY_ATTACHMENT:
                    geometry = geometry_from_bytes(record.data)
                elif isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message):
                    topic = channels.get(record.channel_id)
                    if topic == "/scene/transforms":
                        msg = FrameTransforms.FromString(record.data)
                        pose = np.array(
                            [
                                [t.translation.x, t.translation.y, t.translation.z, t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z]
                                for t in msg.transforms
                            ]
                        )
                        by_time.setdefault(record.log_time, [None, None])[0] = pose
                    elif topic == "/camera/image":
                        img = RawImage.FromString(record.data)
                        by_time.setdefault(record.log_time, [None, None])[1] = np.frombuffer(img.data, np.uint8).reshape(
                            img.height, img.width, 3
                        )
                    elif topic == "/step":
                        step = json.loads(record.data)
                        steps.setdefault(step["episode"], []).append({**step, "time_ns": record.log_time})
                    elif topic == "/episode":
                        info = json.loads(record.data)
                        episode = LoggedEpisode(info)
                        for step in steps.pop(info["episode"], []):
                            pose, image = by_time.pop(step["time_ns"], (None, None))
                            episode.times_ns.append(step["time_ns"])
                            episode.poses.append(pose)
                            episode.images.append(image)
                            episode.steps.append(step)
                        episodes.append(episode)
                    elif topic == "/metrics":
                        metrics.append(json.loads(record.data))
        except InvalidMagic as err:
            raise RunLogError(f"{path} is not an MCAP file ({err})") from err
        except Exception as err:  # noqa: BLE001  a cut mid-record surfaces as EndOfFile, struct or zstd errors
            if meta is None:
                raise RunLogError(f"{path} is damaged before its header was complete ({type(err).__name__}: {err})") from err
            truncated = True
    if meta is None or meta.get("format") != FORMAT:
        raise RunLogError(f"{path} is an MCAP file but not an epg-lerobot run log (no '{FORMAT}' metadata)")
    if geometry is None:
        raise RunLogError(f"{path} has no {GEOMETRY_ATTACHMENT} attachment: the scene cannot be drawn")
    return RunLog(
        path, json.loads(meta["config"]), json.loads(meta["scenario"]), geometry, json.loads(meta["bodies"]), episodes, metrics, truncated
    )
