"""Fast headless rendering of the policy camera.

Meta-World's default settings (4096^2 shadow map, 4x MSAA, the Sawyer's ~47k-vertex meshes) render ~12
frames/s on llvmpipe. Three changes make 48x48 frames cheap without changing what the policy needs to see:

1. no multisampling, shadows or reflections (they do not survive a 48x48 down-sample anyway);
2. a *render-only* copy of the MjModel whose meshes are decimated with fast-simplification (quadric edge
   collapse) to at most `MESH_FACE_BUDGET` faces each; physics keeps the full model;
3. corner cameras are mounted rolled by 180 degrees in Meta-World's XML, so their frames are flipped upright.

`RENDERER_ID` names this look. Datasets record it and policies are trained on it; loading data rendered
with another look is refused (see `check_renderer_id`), so images are never silently mixed.
"""

import atexit
import copy
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import fast_simplification  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

MESH_FACE_BUDGET = 1000
RENDERER_ID = f"epg-lowpoly-v1:faces{MESH_FACE_BUDGET}:nomsaa:noshadow:upright"
ROLLED_CAMERAS = ("corner", "corner2", "corner3", "corner4")


class RendererMismatchError(ValueError):
    """Images rendered with another look than this renderer's."""


def check_renderer_id(found: str | None, where: str) -> None:
    """Refuse data or policies made with another renderer: mixing looks silently ruins learning."""
    if found != RENDERER_ID:
        raise RendererMismatchError(
            f"{where} was rendered with {found!r}, but this epg-lerobot renders {RENDERER_ID!r}. "
            "Re-record the dataset with epg-record (and retrain the policy) so that every image has the same look."
        )


def decimated_render_model(model: mujoco.MjModel, face_budget: int = MESH_FACE_BUDGET) -> mujoco.MjModel:
    """A copy of `model` whose meshes have at most `face_budget` faces, for rendering only.

    The decimated vertices and faces are written into each mesh's existing slots (they only shrink), so the
    copy keeps every index of the original and renders with the physics model's mjData.
    """
    render_model = copy.deepcopy(model)
    for mesh_id in range(render_model.nmesh):
        num_faces = int(render_model.mesh_facenum[mesh_id])
        if num_faces <= face_budget:
            continue
        vert_adr, num_verts = render_model.mesh_vertadr[mesh_id], render_model.mesh_vertnum[mesh_id]
        face_adr = render_model.mesh_faceadr[mesh_id]
        verts = render_model.mesh_vert[vert_adr : vert_adr + num_verts].astype(np.float64)
        faces = render_model.mesh_face[face_adr : face_adr + num_faces]
        new_verts, new_faces = fast_simplification.simplify(verts, faces, target_reduction=1 - face_budget / num_faces)
        normals = _vertex_normals(new_verts, new_faces)
        render_model.mesh_vert[vert_adr : vert_adr + len(new_verts)] = new_verts
        render_model.mesh_vertnum[mesh_id] = len(new_verts)
        render_model.mesh_face[face_adr : face_adr + len(new_faces)] = new_faces
        render_model.mesh_facenum[mesh_id] = len(new_faces)
        normal_adr = render_model.mesh_normaladr[mesh_id]
        render_model.mesh_normal[normal_adr : normal_adr + len(normals)] = normals
        render_model.mesh_normalnum[mesh_id] = len(normals)
        render_model.mesh_facenormal[face_adr : face_adr + len(new_faces)] = new_faces
    return render_model


def _vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    face_normals = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    normals = np.zeros_like(verts)
    for corner in range(3):
        np.add.at(normals, faces[:, corner], face_normals)
    return normals / (np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12)


class CameraRenderer:
    """Renders one fixed camera of a MuJoCo scene into upright uint8 HxWx3 frames.

    Each instance owns its GL context and mujoco.Renderer makes it current on every render, so several
    renderers in one process do not corrupt each other's frames.
    """

    def __init__(self, model: mujoco.MjModel, camera: str, size: int, lowpoly: bool = True) -> None:
        self.model = decimated_render_model(model) if lowpoly else copy.deepcopy(model)
        self.model.vis.quality.offsamples = 0
        self.camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            raise ValueError(f"camera {camera!r} is not in the model")
        self.flip = camera in ROLLED_CAMERAS
        self._renderer = mujoco.Renderer(self.model, size, size)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        atexit.register(self.close)  # free the GL context before EGL itself is torn down at exit

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self.camera_id)
        frame = self._renderer.render()
        return np.ascontiguousarray(frame[::-1, ::-1]) if self.flip else frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        atexit.unregister(self.close)
