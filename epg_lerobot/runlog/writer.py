"""Writing run logs (see the package docstring for the layout)."""

import json
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import register_schema

from epg_lerobot.envs.gym_envs import make_state_env
from epg_lerobot.envs.image_env import SawyerImageEnv
from epg_lerobot.envs.rollout import Episode
from epg_lerobot.envs.task_scenario import Scenario
from epg_lerobot.envs.vector import make_scenario_env
from epg_lerobot.runlog.geometry import extract_geometry, geometry_to_bytes
from epg_lerobot.runlog.scene_update import scene_update

FORMAT = "epg-lerobot-runlog/1"
GEOMETRY_ATTACHMENT = "scene_geometry.safetensors"
EPISODE_GAP_NS = 1_000_000_000
JSON_TOPICS = ("/step", "/episode", "/metrics")
SCENE_TOPIC = "/scene/entities"  # one foxglove.SceneUpdate at time 0: the bodies' shapes, for Foxglove


class GymReplay:
    """A Gymnasium MuJoCo env (by id), stepped like the door env for a replay: model, data, fps, reset, step."""

    def __init__(self, env_id: str) -> None:
        self.env = make_state_env(env_id)
        self.model, self.data = self.env.unwrapped.model, self.env.unwrapped.data
        self.fps = int(self.env.metadata.get("render_fps", 50))

    def reset(self, seed: int) -> None:
        self.env.reset(seed=seed)

    def step(self, action: np.ndarray) -> None:
        self.env.step(action)

    def close(self) -> None:
        self.env.close()


Scene = Scenario | str  # a door or task scenario, or a Gymnasium env id


def replay_env(scene: Scene) -> SawyerImageEnv | GymReplay:
    return GymReplay(scene) if isinstance(scene, str) else make_scenario_env(scene, render=False)


def drawn_model(env: SawyerImageEnv | GymReplay):
    """The model whose geometry a viewer draws: the door's low-poly render model, a Gym env's own."""
    return env._camera.model if isinstance(env, SawyerImageEnv) else env.model


def replay_poses(env: SawyerImageEnv | GymReplay, seed: int, actions: np.ndarray) -> np.ndarray:
    """Body world poses (T, nbody, 7: xyz + quaternion wxyz) at the observation each action was taken on."""
    env.reset(seed=seed)
    poses = []
    for action in actions:
        poses.append(np.concatenate([env.data.xpos, env.data.xquat], axis=1).copy())
        env.step(action)
    return np.stack(poses)


class RunLogWriter:
    def __init__(self, path: str | Path, scene: Scene, config: dict) -> None:
        """`scene`: the door scenario episodes run in (an episode's own scenario wins), or a Gym env id."""
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("wb")
        # small chunks: a crash loses at most the last few steps (a chunk reaches the file when full, or when a
        # /metrics row closes a generation: the log then holds everything up to the last checkpoint)
        self._writer = Writer(self._file, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="epg-lerobot")
        self.scene = scene
        self._envs: dict[str, SawyerImageEnv | GymReplay] = {}
        env = self._env_for(scene)
        self._fps = env.fps
        self._body_names = [env.model.body(i).name or f"body{i}" for i in range(env.model.nbody)]
        self._writer.add_metadata(
            "epg_lerobot",
            {
                "format": FORMAT,
                "config": json.dumps(config),
                "scenario": json.dumps({"env": scene} if isinstance(scene, str) else scene.to_dict()),
                "bodies": json.dumps(self._body_names),
            },
        )
        geometry = extract_geometry(drawn_model(env))
        self._writer.add_attachment(0, 0, GEOMETRY_ATTACHMENT, "application/x-safetensors", geometry_to_bytes(geometry))
        self._channels: dict[str, int] = {}
        self._json_schema = self._writer.register_schema("epg_lerobot.json", "jsonschema", json.dumps({"type": "object"}).encode())
        for topic in JSON_TOPICS:
            self._channels[topic] = self._writer.register_channel(topic, "json", self._json_schema)
        for topic, cls in (("/scene/transforms", FrameTransforms), ("/camera/image", RawImage), (SCENE_TOPIC, SceneUpdate)):
            self._channels[topic] = self._writer.register_channel(topic, "protobuf", register_schema(self._writer, cls))
        self._write(SCENE_TOPIC, 0, scene_update(geometry, self._body_names).SerializeToString())
        self._clock_ns = 0
        self._episodes = 0

    def _env_for(self, scene: Scene) -> SawyerImageEnv | GymReplay:
        key = scene if isinstance(scene, str) else json.dumps(scene.to_dict(), sort_keys=True)
        if key not in self._envs:
            self._envs[key] = replay_env(scene)
        return self._envs[key]

    def _write(self, topic: str, time_ns: int, payload: bytes) -> None:
        self._writer.add_message(self._channels[topic], log_time=time_ns, data=payload, publish_time=time_ns)

    def _json(self, topic: str, time_ns: int, data: dict) -> None:
        self._write(topic, time_ns, json.dumps(data).encode())

    def write_episode(self, episode: Episode, kind: str, generation: int, individual: int | None = None, parent: bool = False) -> int:
        """Log one episode (its observations must have been kept); returns its episode id in the log.

        `kind` says what the episode was to the algorithm (elite, individual, best, validation, eval),
        `individual` its population index, `parent` whether that individual is the unperturbed parent."""
        scene = episode.job.scenario or self.scene
        poses = replay_poses(self._env_for(scene), episode.job.seed, episode.actions)
        episode_id, self._episodes = self._episodes, self._episodes + 1
        start = self._clock_ns
        dt = 1_000_000_000 // self._fps
        images = episode.observations.get("pixels")  # state-space episodes have none
        for t in range(episode.length):
            now = start + t * dt
            msg = FrameTransforms()
            for name, pose in zip(self._body_names, poses[t], strict=True):
                tf = FrameTransform(parent_frame_id="world", child_frame_id=name)
                tf.timestamp.FromNanoseconds(now)
                tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in pose[:3])
                tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z = (float(v) for v in pose[3:])
                msg.transforms.append(tf)
            self._write("/scene/transforms", now, msg.SerializeToString())
            if images is not None:
                h, w, _ = images[t].shape
                image = RawImage(frame_id="policy_camera", width=w, height=h, encoding="rgb8", step=3 * w, data=images[t].tobytes())
                image.timestamp.FromNanoseconds(now)
                self._write("/camera/image", now, image.SerializeToString())
            success = bool(episode.success and t == episode.length - 1)
            self._json(
                "/step",
                now,
                {
                    "episode": episode_id,
                    "t": t,
                    "action": episode.actions[t].tolist(),
                    "reward": float(episode.rewards[t]),
                    "success": success,
                },
            )
        end = start + max(0, episode.length - 1) * dt
        self._json(
            "/episode",
            end,
            {
                "episode": episode_id,
                "kind": kind,
                "generation": generation,
                "individual": individual,
                "parent": parent,
                "seed": episode.job.seed,
                "return": episode.ret,
                "success": episode.success,
                "length": episode.length,
                "start_ns": start,
                "end_ns": end,
                **({scene.offset_key: scene.episode_offset(episode.job.seed).tolist()} if not isinstance(scene, str) else {}),
            },
        )
        self._clock_ns = end + EPISODE_GAP_NS
        self._file.flush()
        return episode_id

    def continue_from(self, previous: Path, last_generation: int) -> None:
        """Copy a resumed run's earlier log up to its checkpoint (the /metrics row of `last_generation`), so
        one run keeps one log; what an interrupted generation logged after that is left out, as it is redone."""
        topics: dict[int, str] = {}
        copied = self._channels.keys() - {SCENE_TOPIC}  # this log wrote its own scene update
        with previous.open("rb") as f:
            try:
                for record in StreamReader(f, validate_crcs=True).records:
                    if isinstance(record, Channel):
                        topics[record.id] = record.topic
                    elif isinstance(record, Message) and topics.get(record.channel_id) in copied:
                        topic = topics[record.channel_id]
                        self._write(topic, record.log_time, record.data)
                        self._clock_ns = max(self._clock_ns, record.log_time + EPISODE_GAP_NS)
                        self._episodes += topic == "/episode"
                        if topic == "/metrics" and json.loads(record.data)["generation"] == last_generation:
                            break
            except Exception:  # noqa: BLE001  a log cut by a crash: keep every record before the cut
                pass
        self._writer.flush()

    def write_metrics(self, row: dict) -> None:
        """One generation's row; it ends the generation, so what it logged goes to the file now (a kill -9
        after this keeps it)."""
        self._json("/metrics", self._clock_ns, row)
        self._writer.flush()

    def close(self) -> None:
        if self._file.closed:
            return
        self._writer.finish()
        self._file.close()
        for env in self._envs.values():
            env.close()
