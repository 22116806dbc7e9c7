"""The scene's visual geometry as a few flat arrays: what a viewer needs to draw the door scene.

Saved in the log as a safetensors attachment (a few hundred kB with the low-poly meshes), rather than the
whole MjModel (22 MB: full-size mesh buffers and textures that a replay does not use).
"""

import mujoco
import numpy as np
from safetensors.numpy import load, save

from epg_lerobot.envs.render import geom_rgba, visible_geoms


def extract_geometry(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Visual geoms only (group < 3 and not fully transparent), meshes compacted to the faces they use."""
    geoms = visible_geoms(model)
    mesh_ids = sorted({int(model.geom_dataid[g]) for g in geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH})
    verts, faces, vert_adr, face_adr, vert_num, face_num = [], [], [], [], [], []
    for mesh in mesh_ids:
        va, vn = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        fa, fn = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        vert_adr.append(sum(vert_num))
        face_adr.append(sum(face_num))
        verts.append(model.mesh_vert[va : va + vn])
        faces.append(model.mesh_face[fa : fa + fn])
        vert_num.append(vn)
        face_num.append(fn)
    mesh_index = {m: i for i, m in enumerate(mesh_ids)}
    return {
        "geom_type": model.geom_type[geoms].astype(np.int32),
        "geom_body": model.geom_bodyid[geoms].astype(np.int32),
        "geom_pos": model.geom_pos[geoms].astype(np.float64),
        "geom_quat": model.geom_quat[geoms].astype(np.float64),
        "geom_size": model.geom_size[geoms].astype(np.float64),
        "geom_rgba": np.stack([geom_rgba(model, g) for g in geoms]).astype(np.float32),
        "geom_mesh": np.array(
            [mesh_index.get(int(model.geom_dataid[g]), -1) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH else -1 for g in geoms],
            np.int32,
        ),
        "mesh_vert": np.concatenate([np.zeros((0, 3)), *verts]).astype(np.float32),  # a Gym robot may have no mesh
        "mesh_face": np.concatenate([np.zeros((0, 3)), *faces]).astype(np.int32),
        "mesh_vert_adr": np.array(vert_adr, np.int64),
        "mesh_vert_num": np.array(vert_num, np.int64),
        "mesh_face_adr": np.array(face_adr, np.int64),
        "mesh_face_num": np.array(face_num, np.int64),
    }


def geometry_to_bytes(geometry: dict[str, np.ndarray]) -> bytes:
    return save(geometry)


def geometry_from_bytes(data: bytes) -> dict[str, np.ndarray]:
    return load(data)
