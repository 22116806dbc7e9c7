"""A viser replay of a run log: the scene in 3D (the door, or a Gym robot), a timeline, the policy camera
(door runs), and the learning curve (success for the door, mean return for Gym runs).

The scene is built from the geometry inside the log: one viser frame per body, posed every step from the
logged FrameTransforms, with the body's visual geoms (meshes and primitives) as children at their
model-local poses.
"""

import threading
import time
from dataclasses import dataclass

import mujoco
import numpy as np
import viser
from viser import uplot

from epg_lerobot.runlog.reader import RunLog


def add_geom(scene, name: str, geometry: dict[str, np.ndarray], i: int):
    """Geom i of the logged geometry as a viser node (planes become a grid)."""
    rgba = geometry["geom_rgba"][i]
    color = tuple(int(255 * c) for c in rgba[:3])
    opacity = float(rgba[3]) if rgba[3] < 1 else None
    pose = {"position": geometry["geom_pos"][i], "wxyz": geometry["geom_quat"][i]}
    size = geometry["geom_size"][i]
    kind = geometry["geom_type"][i]
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        m = geometry["geom_mesh"][i]
        va, vn = geometry["mesh_vert_adr"][m], geometry["mesh_vert_num"][m]
        fa, fn = geometry["mesh_face_adr"][m], geometry["mesh_face_num"][m]
        return scene.add_mesh_simple(
            name, geometry["mesh_vert"][va : va + vn], geometry["mesh_face"][fa : fa + fn], color=color, opacity=opacity, **pose
        )
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return scene.add_box(name, color=color, dimensions=2 * size, opacity=opacity, **pose)
    if kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
        return scene.add_icosphere(name, radius=float(size[0]), color=color, opacity=opacity, **pose)
    if kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        # viser cylinders run along their local z, as MuJoCo's do
        return scene.add_cylinder(name, radius=float(size[0]), height=float(2 * size[1]), color=color, opacity=opacity, **pose)
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        return scene.add_grid(name, width=4.0, height=4.0, **pose)
    return None


def build_scene(server: viser.ViserServer, geometry: dict[str, np.ndarray], num_bodies: int) -> tuple[dict[int, object], int]:
    """Body frames (body id -> handle) and the number of geom nodes added under them."""
    frames = {body: server.scene.add_frame(f"/scene/body{body}", show_axes=False) for body in range(num_bodies)}
    added = 0
    for i, body in enumerate(geometry["geom_body"]):
        if add_geom(server.scene, f"/scene/body{body}/geom{i}", geometry, i) is not None:
            added += 1
    return frames, added


def _enlarged(image: np.ndarray, factor: int = 4) -> np.ndarray:
    """The 48x48 policy image with visible pixels (nearest neighbour), as the policy sees it."""
    return np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)


@dataclass
class Playback:
    episode: int = 0
    step: int = 0
    playing: bool = False
    speed: float = 1.0


class ReplayViewer:
    def __init__(self, log: RunLog, host: str = "127.0.0.1", port: int = 8080) -> None:
        if not log.episodes:
            raise ValueError(f"{log.path} holds no complete episode to replay")
        self.log = log
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.set_up_direction("+z")
        self.gym = "env" in log.scenario  # a state-space run: no camera, returns instead of success
        if self.gym:  # look at the robot where its first episode starts
            look_at = log.episodes[0].poses[0][1:, :3].mean(axis=0)
            self.server.initial_camera.position, self.server.initial_camera.look_at = tuple(look_at + (1.5, -1.5, 1.0)), tuple(look_at)
        else:
            self.server.initial_camera.position = (1.1, -0.5, 0.9)
            self.server.initial_camera.look_at = (0.0, 0.7, 0.1)
        self.frames, self.num_geoms = build_scene(self.server, log.geometry, len(log.body_names))
        self.state = Playback()
        self._lock = threading.Lock()
        self._build_gui()
        self.show(0, 0)

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    def _build_gui(self) -> None:
        gui = self.server.gui
        labels = [episode.label for episode in self.log.episodes]
        self.episode_picker = gui.add_dropdown("episode", options=labels, initial_value=labels[0])
        self.play = gui.add_checkbox("play", initial_value=False)
        self.speed = gui.add_slider("speed", min=0.1, max=4.0, step=0.1, initial_value=1.0)
        self.timeline = gui.add_slider("step", min=0, max=max(1, len(self.log.episodes[0].steps) - 1), step=1, initial_value=0)
        stepper = gui.add_button_group("step by one", options=["< prev", "next >"])
        first = self.log.episodes[0].images[0]
        self.image = None if first is None else gui.add_image(_enlarged(first), label="policy camera")
        self.info = gui.add_markdown("")
        self._add_curve()

        @self.episode_picker.on_update
        def _(_) -> None:
            index = labels.index(self.episode_picker.value)
            self.timeline.max = max(1, len(self.log.episodes[index].steps) - 1)
            self.show(index, 0)

        @self.timeline.on_update
        def _(_) -> None:
            if int(self.timeline.value) != self.state.step:
                self.show(self.state.episode, int(self.timeline.value))

        @stepper.on_click
        def _(_) -> None:
            self.show(self.state.episode, self.state.step + (1 if stepper.value == "next >" else -1))

    def _add_curve(self) -> None:
        key, label = ("eval_return", "mean return") if self.gym else ("success_rate", "success rate")
        rows = [r for r in self.log.metrics if key in r]
        if len(rows) < 1:
            return
        x = np.array([r["env_steps"] for r in rows], dtype=np.float64)
        y = np.array([r[key] for r in rows], dtype=np.float64)
        self.server.gui.add_uplot(
            data=(x, y),
            series=(uplot.Series(label="learning env steps"), uplot.Series(label=label, stroke="#1f77b4", width=2)),
            title=f"{label} (held-out) vs env steps",
            scales={"x": {"time": False}, "y": {} if self.gym else {"range": (0.0, 1.0)}},
            aspect=1.6,
        )

    def show(self, episode_index: int, step: int) -> None:
        """Pose every body, show the camera frame and the step's numbers for (episode, step)."""
        episode = self.log.episodes[episode_index]
        step = int(np.clip(step, 0, len(episode.steps) - 1))
        with self._lock:
            self.state.episode, self.state.step = episode_index, step
            pose = episode.poses[step]
            with self.server.atomic():
                for body, frame in self.frames.items():
                    frame.position = pose[body, :3]
                    frame.wxyz = pose[body, 3:]
                if self.image is not None:
                    self.image.image = _enlarged(episode.images[step])
            self.timeline.value = step
            data = episode.steps[step]
            self.info.content = (
                f"**{episode.label}**  \nstep {step} / {len(episode.steps) - 1}, reward {data['reward']:.2f}, "
                f"action {np.round(data['action'], 2).tolist()}"
            )

    def run(self, fps: float = 30.0, duration_s: float | None = None) -> None:
        """Serve and play until interrupted (or for duration_s, for tests)."""
        end = None if duration_s is None else time.monotonic() + duration_s
        while end is None or time.monotonic() < end:
            if self.play.value:
                episode = self.log.episodes[self.state.episode]
                self.show(self.state.episode, (self.state.step + 1) % len(episode.steps))
            time.sleep(1.0 / (fps * float(self.speed.value)))

    def stop(self) -> None:
        self.server.stop()
