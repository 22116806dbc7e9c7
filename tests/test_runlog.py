import json
import socket
import urllib.request
from pathlib import Path

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from epg_lerobot.envs.door import DoorEnv
from epg_lerobot.envs.gym_envs import make_state_env
from epg_lerobot.envs.rollout import EpisodeJob, collect_episodes
from epg_lerobot.envs.scenario import DoorScenario
from epg_lerobot.envs.vector import make_image_pool
from epg_lerobot.policies.loading import load_policy
from epg_lerobot.runlog import RunLogError, RunLogWriter, read_run_log

ROOT = Path(__file__).parents[1]
SCENARIO = DoorScenario(horizon=20)


@pytest.fixture(scope="module")
def episodes():
    loaded = load_policy(ROOT / "policies" / "door_bc")
    envs = make_image_pool([SCENARIO])
    jobs = [EpisodeJob(seed) for seed in (11, 12, 13)]
    try:
        return collect_episodes(envs, jobs, lambda obs, _: loaded.act(obs, deterministic=False))
    finally:
        envs.close()


@pytest.fixture(scope="module")
def log_path(episodes, tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    writer = RunLogWriter(path, SCENARIO, {"algo": "test"})
    for i, episode in enumerate(episodes):
        writer.write_episode(episode, "elite", generation=0, individual=i)
    writer.write_metrics({"generation": 0, "env_steps": 60, "success_rate": 0.5})
    writer.close()
    return path


def test_log_reads_back_with_mcaps_reader(log_path, episodes):
    steps = sum(ep.length for ep in episodes)
    counts, schemas = {}, {}
    with log_path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = ["/scene/transforms", "/camera/image", "/scene/entities"]
        for schema, channel, _message, _decoded in reader.iter_decoded_messages(topics=topics):
            schemas[channel.topic] = schema.name
        for channel_id, count in summary.statistics.channel_message_counts.items():
            counts[summary.channels[channel_id].topic] = count
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = [a.name for a in reader.iter_attachments()]
    assert counts == {
        "/scene/transforms": steps,
        "/camera/image": steps,
        "/scene/entities": 1,
        "/step": steps,
        "/episode": 3,
        "/metrics": 1,
    }
    assert schemas == {
        "/scene/transforms": "foxglove.FrameTransforms",
        "/camera/image": "foxglove.RawImage",
        "/scene/entities": "foxglove.SceneUpdate",
    }
    assert json.loads(metadata["epg_lerobot"]["scenario"])["horizon"] == 20
    assert attachments == ["scene_geometry.safetensors"]
    assert log_path.stat().st_size < 3_000_000


def test_logged_poses_equal_mjdata_and_images_equal_observations(log_path, episodes):
    log = read_run_log(log_path)
    assert not log.truncated and len(log.episodes) == 3
    env = DoorEnv(SCENARIO)
    for logged, episode in zip(log.episodes, episodes, strict=True):
        assert logged.info["seed"] == episode.job.seed and logged.info["return"] == episode.ret
        env.reset(seed=episode.job.seed)
        for t, action in enumerate(episode.actions):
            np.testing.assert_allclose(logged.poses[t][:, :3], env.data.xpos, atol=1e-12)
            np.testing.assert_allclose(logged.poses[t][:, 3:], env.data.xquat, atol=1e-12)
            np.testing.assert_array_equal(logged.images[t], episode.observations["pixels"][t])
            env.step(action)
    assert log.metrics == [{"generation": 0, "env_steps": 60, "success_rate": 0.5}]


def place(body_poses: np.ndarray, body: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions and rotation matrices of shapes fixed in their bodies, from the bodies' (xpos, xquat)."""
    body_rot = np.stack([_matrix(q) for q in body_poses[body, 3:]])
    rot = body_rot @ np.stack([_matrix(q) for q in quat])
    return body_poses[body, :3] + np.einsum("nij,nj->ni", body_rot, pos), rot.reshape(-1, 9)


def _matrix(quat: np.ndarray) -> np.ndarray:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, quat)
    return out.reshape(3, 3)


def test_the_logged_scene_at_the_logged_poses_renders_the_logged_images(log_path):
    """What epg-view draws is what the policy saw: the log's geometry placed at the logged body poses (no
    physics), drawn by the policy camera's renderer, gives back the logged camera images."""
    from epg_lerobot.envs.render import CameraRenderer

    log = read_run_log(log_path)
    env = DoorEnv(SCENARIO, render=False)
    env.reset(seed=0)
    model, data, geometry = env.model, env.data, log.geometry
    renderer = CameraRenderer(model, SCENARIO.camera, SCENARIO.image_size)
    assert geometry["geom_body"].tolist() == model.geom_bodyid[renderer.geoms].tolist()
    try:
        for episode in log.episodes:
            for t in (0, len(episode.poses) // 2, len(episode.poses) - 1):
                poses = episode.poses[t]
                data.geom_xpos[renderer.geoms], data.geom_xmat[renderer.geoms] = place(
                    poses, geometry["geom_body"], geometry["geom_pos"], geometry["geom_quat"]
                )
                sites = renderer.sites
                data.site_xpos[sites], data.site_xmat[sites] = place(
                    poses, model.site_bodyid[sites], model.site_pos[sites], model.site_quat[sites]
                )
                image, logged = renderer.render(data).astype(int), episode.images[t].astype(int)
                assert np.mean(np.abs(image - logged)) < 0.2 and np.mean(image == logged) > 0.995, (episode.info["seed"], t)
    finally:
        renderer.close()


def test_the_scene_update_decodes_with_foxgloves_schema_and_holds_one_entity_per_visual_body(log_path):
    """Foxglove draws the scene from /scene/entities: decoded with Foxglove's published protobuf schema (not
    ours), one entity per body that has visual geoms, in that body's frame (the frames /scene/transforms
    poses), with one shape per geom, meshes as triangle lists of whole triangles."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    with log_path.open("rb") as f:
        (message,) = [m for _, channel, m in make_reader(f).iter_messages(topics=["/scene/entities"])]
    update = SceneUpdate.FromString(message.data)
    model = DoorEnv(SCENARIO).model
    visual = [g for g in range(model.ngeom) if model.geom_group[g] < 3 and model.geom_rgba[g][3] > 0]
    bodies = {model.body(int(model.geom_bodyid[g])).name for g in visual}
    log = read_run_log(log_path)
    assert {e.id for e in update.entities} == {e.frame_id for e in update.entities} == set(log.body_names) & bodies
    assert len(update.entities) == len(set(log.geometry["geom_body"].tolist())) > 10
    shapes = sum(len(e.triangles) + len(e.cubes) + len(e.spheres) + len(e.cylinders) for e in update.entities)
    assert shapes == len(log.geometry["geom_type"])
    triangles = [t for e in update.entities for t in e.triangles]
    assert triangles and all(len(t.points) % 3 == 0 and t.color.a > 0 for t in triangles)
    hand = next(e for e in update.entities if e.id == "hand")
    assert hand.frame_locked and (len(hand.triangles) + len(hand.cubes) + len(hand.cylinders)) > 0


def test_a_gym_log_holds_the_rollouts_mjdata_at_every_step_and_replays_in_the_viewer(tmp_path):
    """Swimmer: the poses in the log equal the rollout env's own mjData at every step (read while the policy
    acted on it), the scene is the env's model, and epg-view's replay poses its bodies from them."""
    import torch

    from epg_lerobot.envs.gym_envs import make_state_pool
    from epg_lerobot.policies.loading import make_state_policy
    from epg_lerobot.viewer.replay import ReplayViewer

    envs = make_state_pool("Swimmer-v5")
    torch.manual_seed(0)
    loaded = make_state_policy(envs.single_observation_space["agent_pos"].shape[0], envs.single_action_space.shape[0])
    seen = []

    def act(obs, ids):
        data = envs.envs[0].unwrapped.data  # the observation's state: the action is taken on it
        seen.append(np.concatenate([data.xpos, data.xquat], axis=1).copy())
        return loaded.act(obs, deterministic=False)

    try:
        (episode,) = collect_episodes(envs, [EpisodeJob(3)], act, keep_observations=False)
    finally:
        envs.close()
    path = tmp_path / "swimmer.mcap"
    writer = RunLogWriter(path, "Swimmer-v5", {"algo": "test"})
    writer.write_episode(episode, "elite", generation=0, individual=1)
    writer.write_metrics({"generation": 0, "env_steps": episode.length, "success_rate": 0.0, "eval_return": episode.ret})
    writer.close()
    log = read_run_log(path)
    (logged,) = log.episodes
    assert log.scenario == {"env": "Swimmer-v5"} and logged.info["seed"] == 3 and "door_offset" not in logged.info
    assert len(logged.poses) == episode.length == 1000 and logged.images[0] is None
    np.testing.assert_allclose(np.stack(logged.poses), np.stack(seen), atol=1e-12)
    model = make_state_env("Swimmer-v5").unwrapped.model
    assert len(log.body_names) == model.nbody and len(log.geometry["geom_type"]) == model.ngeom  # the floor and 3 capsules
    viewer = ReplayViewer(log, "127.0.0.1", free_port())
    try:
        assert viewer.gym and viewer.image is None
        viewer.show(0, 500)
        np.testing.assert_allclose(viewer.frames[1].position, logged.poses[500][1, :3])
    finally:
        viewer.stop()


def test_a_truncated_log_still_yields_its_complete_episodes(log_path, tmp_path):
    data = log_path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.8)])
    log = read_run_log(cut)
    assert log.truncated
    assert 1 <= len(log.episodes) < 3
    for episode in log.episodes:
        assert len(episode.steps) == episode.info["length"] and all(p is not None for p in episode.poses)


def test_bad_files_get_a_clear_message(tmp_path, log_path):
    text = tmp_path / "notes.mcap"
    text.write_text("hello, not a log")
    with pytest.raises(RunLogError, match="not an MCAP file"):
        read_run_log(text)
    from mcap.writer import Writer

    other = tmp_path / "other.mcap"
    with other.open("wb") as f:
        writer = Writer(f)
        writer.start()
        writer.finish()
    with pytest.raises(RunLogError, match="not an epg-lerobot run log"):
        read_run_log(other)
    stub = tmp_path / "stub.mcap"
    stub.write_bytes(log_path.read_bytes()[:40])
    with pytest.raises(RunLogError):
        read_run_log(stub)
    with pytest.raises(RunLogError, match="is not a file"):
        read_run_log(tmp_path / "missing.mcap")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_viewer_serves_the_page_and_builds_the_scene(log_path):
    from epg_lerobot.viewer.replay import ReplayViewer

    log = read_run_log(log_path)
    viewer = ReplayViewer(log, "127.0.0.1", free_port())
    try:
        assert viewer.url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(viewer.url, timeout=10) as response:
            assert response.status == 200 and b"<html" in response.read().lower()
        model = DoorEnv(SCENARIO).model
        visual = [g for g in range(model.ngeom) if model.geom_group[g] < 3 and model.geom_rgba[g][3] > 0]
        assert len(viewer.frames) == model.nbody
        assert viewer.num_geoms == len(log.geometry["geom_type"]) >= len(visual) - 5 > 20
        viewer.show(1, 7)
        pose = log.episodes[1].poses[7]
        hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand")
        np.testing.assert_allclose(viewer.frames[hand].position, pose[hand, :3])
        assert viewer.timeline.value == 7
    finally:
        viewer.stop()


def test_epg_view_cli_refuses_a_bad_file(tmp_path, capsys):
    from epg_lerobot.cli.view import main

    bad = tmp_path / "bad.mcap"
    bad.write_text("nope")
    assert main([str(bad), "--duration_s", "0.1"]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


def test_epg_view_takes_the_next_free_port_and_refuses_a_host_it_cannot_bind(log_path, capsys):
    from epg_lerobot.cli.view import free_port as view_port
    from epg_lerobot.cli.view import main

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        chosen = view_port("127.0.0.1", port)
        assert port < chosen < port + 20  # the next free one, not a random one
    assert main([str(log_path), "--host", "203.0.113.7"]) == 2  # TEST-NET-3: no interface of this machine has it
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: --host 203.0.113.7 --port 8080: cannot serve there")
