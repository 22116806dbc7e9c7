"""The scene's visual geometry as one foxglove.SceneUpdate: an entity per body that has visual geoms, in that
body's frame, so a run log opened in Foxglove shows the arm and the door moving with /scene/transforms
rather than bare axes. Built from the same geometry the log attaches for epg-view (`geometry.py`)."""

import mujoco
import numpy as np
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

PLANE_HALF_SIZE = 2.0  # m: MuJoCo's infinite floor, drawn as a 4 m square


def scene_update(geometry: dict[str, np.ndarray], body_names: list[str]) -> SceneUpdate:
    update = SceneUpdate()
    for body in sorted(set(geometry["geom_body"].tolist())):
        entity = update.entities.add(id=body_names[body], frame_id=body_names[body], frame_locked=True)
        for i in np.flatnonzero(geometry["geom_body"] == body):
            add_primitive(entity, geometry, int(i))
    return update


def add_primitive(entity: SceneEntity, geometry: dict[str, np.ndarray], i: int) -> None:
    """Geom i at its pose in its body's frame: meshes as triangle lists, the rest as Foxglove's primitives
    (MuJoCo sizes are half-extents and radii; Foxglove's are full extents)."""
    kind, size = geometry["geom_type"][i], geometry["geom_size"][i]
    (x, y, z), (qw, qx, qy, qz) = geometry["geom_pos"][i], geometry["geom_quat"][i]
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        shape = entity.triangles.add()
        m = geometry["geom_mesh"][i]
        va, vn = geometry["mesh_vert_adr"][m], geometry["mesh_vert_num"][m]
        fa, fn = geometry["mesh_face_adr"][m], geometry["mesh_face_num"][m]
        for vx, vy, vz in geometry["mesh_vert"][va : va + vn][geometry["mesh_face"][fa : fa + fn].reshape(-1)]:
            shape.points.add(x=float(vx), y=float(vy), z=float(vz))
    elif kind in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_PLANE):
        shape = entity.cubes.add()
        half = size if kind == mujoco.mjtGeom.mjGEOM_BOX else (size[0] or PLANE_HALF_SIZE, size[1] or PLANE_HALF_SIZE, 0.0005)
        shape.size.x, shape.size.y, shape.size.z = (float(2 * h) for h in half)
    elif kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
        shape = entity.spheres.add()
        radii = size if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID else np.full(3, size[0])
        shape.size.x, shape.size.y, shape.size.z = (float(2 * r) for r in radii)
    elif kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        shape = entity.cylinders.add(bottom_scale=1.0, top_scale=1.0)  # along the local z, as MuJoCo's
        shape.size.x = shape.size.y = float(2 * size[0])
        shape.size.z = float(2 * size[1])
    else:
        return
    shape.pose.position.x, shape.pose.position.y, shape.pose.position.z = float(x), float(y), float(z)
    orientation = shape.pose.orientation
    orientation.w, orientation.x, orientation.y, orientation.z = float(qw), float(qx), float(qy), float(qz)
    r, g, b, a = (float(c) for c in geometry["geom_rgba"][i])
    shape.color.r, shape.color.g, shape.color.b, shape.color.a = r, g, b, a
