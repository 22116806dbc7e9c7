"""Fast headless rendering of the policy camera: the whole scene in one draw call.

Measured on llvmpipe (the CPU OpenGL of these machines): a 48x48 frame costs ~0.1-0.15 us per triangle
drawn, and MuJoCo's own renderer adds ~1 ms of fixed cost per frame (per-geom state changes, lights,
decor); Meta-World's defaults (4096^2 shadow map, 4x MSAA, the Sawyer's ~68k mesh faces) render ~10
frames/s. This renderer keeps what the policy needs to see and drops the rest:

1. meshes with more than `DETAILED_FACES` faces (the Sawyer's links, pedestal, table, door handle) are
   replaced by their convex hull simplified to at most `HULL_FACES` faces (fast-simplification): a link
   is a few pixels wide at 48x48, and unlike decimating the raw mesh, which tears holes in thin parts,
   the hull stays closed; primitives are tessellated coarsely; ~1,600 triangles in all;
2. every visible geom's and site's triangles go into one vertex buffer tagged with its index; per frame
   only the poses (from mjData) are uploaded, and the scene is drawn with one call and read back once;
3. back faces are culled; MuJoCo's lights (headlight + the model's directional lights, diffuse and
   ambient) shade flat material colours per vertex (a textured material gets its texture's mean colour);
   no shadows, reflections, specular highlights or multisampling, which a 48x48 frame cannot show anyway.
   One known difference: MuJoCo clamps a lit colour to 1 before it multiplies in the texture, this renderer
   after, so a textured surface lit above 1 is brighter here (the table and floor seen from topview, lit 1.36:
   0.78-0.82 of its pixels within 60/255 of MuJoCo's, against 0.96-0.98 for corner4);
4. corner cameras are mounted rolled by 180 degrees in Meta-World's XML, so their frames are flipped upright.

`renderer_id.RENDERER_ID` names this look. Datasets record it and policies are trained on it; loading data
rendered with another look is refused (see `check_renderer_id`), so images are never silently mixed.
"""

import atexit
import copy
import ctypes
import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")  # llvmpipe: a 48x48 frame is one tile; helper threads only add syncs

import fast_simplification  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from OpenGL import GL  # noqa: E402  (after mujoco, which picks PyOpenGL's EGL platform)
from OpenGL.raw.GL.VERSION import GL_1_0, GL_1_1, GL_2_0  # noqa: E402  (unwrapped calls: a frame's hot path)
from scipy.spatial import ConvexHull  # noqa: E402

from epg_lerobot.envs.renderer_id import DETAILED_FACES, HULL_FACES  # noqa: E402

ROLLED_CAMERAS = ("corner", "corner2", "corner3", "corner4")
FLOATS = ctypes.POINTER(ctypes.c_float)
VISIBLE_GROUPS = (0, 1, 2)  # MuJoCo's default visible geom groups

VERTEX_SHADER = """
#version 330
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec3 color;
layout(location = 3) in float slot;
uniform vec4 poses[3 * NUM_SHAPES];  // rows of each geom's and site's [R | t]
uniform mat4 view_projection;
uniform vec3 eye;
uniform vec3 light_dirs[NUM_LIGHTS];
uniform float light_diffuse[NUM_LIGHTS];
uniform float ambient;
out vec3 v_color;
void main() {
    int g = 3 * int(slot);
    vec4 r0 = poses[g], r1 = poses[g + 1], r2 = poses[g + 2];
    vec3 world = vec3(dot(r0.xyz, position) + r0.w, dot(r1.xyz, position) + r1.w, dot(r2.xyz, position) + r2.w);
    vec3 n = normalize(vec3(dot(r0.xyz, normal), dot(r1.xyz, normal), dot(r2.xyz, normal)));
    if (dot(n, eye - world) < 0.0) n = -n;  // two-sided, as MuJoCo lights geoms
    float light = ambient;
    for (int i = 0; i < NUM_LIGHTS; ++i) light += light_diffuse[i] * max(dot(n, -light_dirs[i]), 0.0);
    v_color = min(color * light, 1.0);
    gl_Position = view_projection * vec4(world, 1.0);
}
"""
FRAGMENT_SHADER = """
#version 330
in vec3 v_color;
out vec4 frag;
void main() {
    frag = vec4(v_color, 1.0);
}
"""


# ---------------------------------------------------------------------------------------------------------
# geometry: (vertices, normals, faces) of each visible geom and site in its own frame


def hull_mesh(verts: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of `verts`, outward-oriented and simplified to at most `max_faces` faces."""
    hull = ConvexHull(verts)
    used = np.unique(hull.simplices)
    remap = np.full(len(verts), -1)
    remap[used] = np.arange(len(used))
    points, faces = verts[used], remap[hull.simplices]
    normals = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    inward = ((points[faces[:, 0]] - points.mean(axis=0)) * normals).sum(axis=1) < 0
    faces[inward] = faces[inward][:, ::-1]
    if len(faces) > max_faces:
        points, faces = fast_simplification.simplify(points, faces, target_reduction=1 - max_faces / len(faces))
    return points, faces


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    face_normals = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    normals = np.zeros_like(verts)
    for corner in range(3):
        np.add.at(normals, faces[:, corner], face_normals)
    return normals / (np.linalg.norm(normals, axis=1, keepdims=True) + 1e-12)


def render_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of `model` whose detailed meshes are replaced by their simplified hulls, for rendering only.

    The hull's vertices and faces are written into each mesh's existing slots (they only shrink), so the
    copy keeps every index of the original and renders with the physics model's mjData. The replay viewer
    draws the same meshes (runlog.geometry).
    """
    hulled = copy.deepcopy(model)
    for mesh_id in range(hulled.nmesh):
        if hulled.mesh_facenum[mesh_id] <= DETAILED_FACES:
            continue
        vert_adr, face_adr, normal_adr = hulled.mesh_vertadr[mesh_id], hulled.mesh_faceadr[mesh_id], hulled.mesh_normaladr[mesh_id]
        verts, faces = hull_mesh(hulled.mesh_vert[vert_adr : vert_adr + hulled.mesh_vertnum[mesh_id]].astype(np.float64), HULL_FACES)
        hulled.mesh_vert[vert_adr : vert_adr + len(verts)] = verts
        hulled.mesh_vertnum[mesh_id] = len(verts)
        hulled.mesh_face[face_adr : face_adr + len(faces)] = faces
        hulled.mesh_facenum[mesh_id] = len(faces)
        hulled.mesh_normal[normal_adr : normal_adr + len(verts)] = vertex_normals(verts, faces)
        hulled.mesh_normalnum[mesh_id] = len(verts)
        hulled.mesh_facenormal[face_adr : face_adr + len(faces)] = faces
    return hulled


def mesh_geometry(model: mujoco.MjModel, mesh_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One vertex per face corner, with MuJoCo's per-corner normals (sharp where the mesh is sharp)."""
    face_adr, num_faces = model.mesh_faceadr[mesh_id], model.mesh_facenum[mesh_id]
    faces = model.mesh_face[face_adr : face_adr + num_faces].reshape(-1)
    normal_ids = model.mesh_facenormal[face_adr : face_adr + num_faces].reshape(-1)
    verts = model.mesh_vert[model.mesh_vertadr[mesh_id] + faces]
    normals = model.mesh_normal[model.mesh_normaladr[mesh_id] + normal_ids]
    return verts.astype(np.float64), normals.astype(np.float64), np.arange(3 * num_faces).reshape(-1, 3)


def box_geometry(half: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    verts, normals, faces = [], [], []
    for axis in range(3):
        u, w = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            base = len(verts)
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                corner = np.zeros(3)
                corner[[axis, u, w]] = sign, a, b
                verts.append(corner * half)
                normals.append(np.eye(3)[axis] * sign)
            faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return np.array(verts), np.array(normals), np.array(faces)


def sphere_geometry(radius: float, rings: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta, phi = np.meshgrid(np.linspace(0, np.pi, rings + 1), np.linspace(0, 2 * np.pi, 2 * rings + 1), indexing="ij")
    unit = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1).reshape(-1, 3)
    cols = 2 * rings + 1
    faces = [[i * cols + j, (i + 1) * cols + j, i * cols + j + 1] for i in range(rings) for j in range(2 * rings)]
    faces += [[i * cols + j + 1, (i + 1) * cols + j, (i + 1) * cols + j + 1] for i in range(rings) for j in range(2 * rings)]
    return unit * radius, unit, np.array(faces)


def capsule_geometry(radius: float, half_length: float, rings: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A sphere whose two halves are pulled apart by the cylinder's length (`rings` odd: no vertex on the
    equator, so the band across it becomes the side)."""
    verts, normals, faces = sphere_geometry(radius, rings)
    verts = verts + np.sign(verts[:, 2:3]) * np.array([0.0, 0.0, half_length])
    return verts, normals, faces


def cylinder_geometry(radius: float, half_length: float, segments: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    angles = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(segments)], -1)
    side = np.concatenate([ring * [radius, radius, 0] + [0, 0, z] for z in (-half_length, half_length)])
    verts, normals = [side], [np.concatenate([ring, ring])]
    k = np.arange(segments)
    faces = [
        np.stack([k, (k + 1) % segments, segments + k], 1),
        np.stack([(k + 1) % segments, segments + (k + 1) % segments, segments + k], 1),
    ]
    for cap, z in enumerate((-half_length, half_length)):
        base = 2 * segments + cap * (segments + 1)
        verts.append(np.vstack([[0, 0, z], ring * [radius, radius, 0] + [0, 0, z]]))
        normals.append(np.tile([0, 0, np.sign(z)], (segments + 1, 1)))
        faces.append(np.stack([np.full(segments, base), base + 1 + k, base + 1 + (k + 1) % segments], 1))
    return np.concatenate(verts), np.concatenate(normals).astype(np.float64), np.concatenate(faces)


def plane_geometry(half_x: float, half_y: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    half_x, half_y = half_x or 10.0, half_y or 10.0  # size 0: MuJoCo's infinite plane
    verts = np.array([[-half_x, -half_y, 0], [half_x, -half_y, 0], [half_x, half_y, 0], [-half_x, half_y, 0]], np.float64)
    return verts, np.tile([0.0, 0.0, 1.0], (4, 1)), np.array([[0, 1, 2], [0, 2, 3]])


def shape_geometry(model: mujoco.MjModel, kind: int, size: np.ndarray, mesh_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        return mesh_geometry(model, mesh_id)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return box_geometry(size)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return sphere_geometry(size[0])
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return cylinder_geometry(size[0], size[1])
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return capsule_geometry(size[0], size[1])
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        verts, normals, faces = sphere_geometry(1.0)
        return verts * size, normals, faces
    if kind == mujoco.mjtGeom.mjGEOM_PLANE:
        return plane_geometry(size[0], size[1])
    raise ValueError(f"shape type {mujoco.mjtGeom(kind).name} is not supported by the policy-camera renderer")


def geom_rgba(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """MuJoCo's colour rule: the material's rgba if the geom has a material, else the geom's own."""
    material = model.geom_matid[geom_id]
    return model.mat_rgba[material] if material >= 0 else model.geom_rgba[geom_id]


def visible_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom_group[g] in VISIBLE_GROUPS and geom_rgba(model, g)[3] > 0]


def visible_sites(model: mujoco.MjModel) -> list[int]:
    return [s for s in range(model.nsite) if model.site_group[s] in VISIBLE_GROUPS and model.site_rgba[s, 3] > 0]


def texture_mean_rgb(model: mujoco.MjModel, texture_id: int) -> np.ndarray:
    adr, channels = model.tex_adr[texture_id], model.tex_nchannel[texture_id]
    size = model.tex_width[texture_id] * model.tex_height[texture_id] * channels
    return model.tex_data[adr : adr + size].reshape(-1, channels)[:, :3].mean(axis=0) / 255.0


def shaded_color(model: mujoco.MjModel, rgba: np.ndarray, material: int) -> np.ndarray:
    """rgb, times the mean colour of the material's texture (a 48x48 frame cannot show the texture itself)."""
    textures = [t for t in model.mat_texid[material] if t >= 0] if material >= 0 else []
    return rgba[:3].astype(np.float64) * (texture_mean_rgb(model, textures[0]) if textures else 1.0)


def scene_buffers(model: mujoco.MjModel, geoms: list[int], sites: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Interleaved float32 vertices (position, normal, colour, slot) and uint32 triangle indices; geom k has
    slot k, site k slot len(geoms) + k."""
    shapes = [
        (model.geom_type[g], model.geom_size[g], model.geom_dataid[g], shaded_color(model, geom_rgba(model, g), model.geom_matid[g]))
        for g in geoms
    ]
    shapes += [(model.site_type[s], model.site_size[s], -1, shaded_color(model, model.site_rgba[s], model.site_matid[s])) for s in sites]
    vertices, indices, base = [], [], 0
    for slot, (kind, size, mesh_id, color) in enumerate(shapes):
        verts, normals, faces = shape_geometry(model, kind, size, mesh_id)
        vertices.append(np.hstack([verts, normals, np.tile(color, (len(verts), 1)), np.full((len(verts), 1), slot)]))
        indices.append(faces + base)
        base += len(verts)
    return np.concatenate(vertices).astype(np.float32), np.concatenate(indices).astype(np.uint32)


def sky_color(model: mujoco.MjModel) -> np.ndarray:
    skyboxes = [t for t in range(model.ntex) if model.tex_type[t] == mujoco.mjtTexture.mjTEXTURE_SKYBOX]
    return texture_mean_rgb(model, skyboxes[0]) if skyboxes else np.zeros(3)


# ---------------------------------------------------------------------------------------------------------


def view_projection(model: mujoco.MjModel, data: mujoco.MjData, camera_id: int) -> np.ndarray:
    """MuJoCo's camera: looks down its -z axis with y up, vertical field of view cam_fovy."""
    rotation, position = data.cam_xmat[camera_id].reshape(3, 3), data.cam_xpos[camera_id]
    view = np.eye(4)
    view[:3, :3], view[:3, 3] = rotation.T, -rotation.T @ position
    near, far = model.vis.map.znear * model.stat.extent, model.vis.map.zfar * model.stat.extent
    f = 1.0 / np.tan(np.deg2rad(model.cam_fovy[camera_id]) / 2)
    projection = np.array([[f, 0, 0, 0], [0, f, 0, 0], [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)], [0, 0, -1, 0]])
    return projection @ view


class CameraRenderer:
    """Renders one camera of a MuJoCo scene into upright uint8 HxWx3 frames, one draw call per frame.

    Geometry and colours are taken from `model` once; poses come from the mjData passed to render(), so
    anything the physics moves (joints, mocap, geom_pos edits like the handle offset) moves in the image.
    Each instance owns its GL context and makes it current on every render.
    """

    def __init__(self, model: mujoco.MjModel, camera: str, size: int) -> None:
        self.model, self.size = render_model(model), size
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            raise ValueError(f"camera {camera!r} is not in the model")
        self.flip = camera in ROLLED_CAMERAS
        self.geoms, self.sites = np.array(visible_geoms(model), int), np.array(visible_sites(model), int)
        vertices, indices = scene_buffers(self.model, list(self.geoms), list(self.sites))
        self.num_indices = indices.size
        self._poses = np.zeros((len(self.geoms) + len(self.sites), 3, 4), np.float32)
        self._read = np.zeros((size, size, 3), np.uint8)
        fixed = mujoco.mjtCamLight.mjCAMLIGHT_FIXED
        world_fixed_lights = all(model.light_bodyid == 0) and all(model.light_mode == fixed)
        self._static_view = model.cam_bodyid[self.camera_id] == 0 and model.cam_mode[self.camera_id] == fixed and world_fixed_lights
        self._view_set = False
        self._context = mujoco.GLContext(size, size)
        self._context.make_current()
        self._program = _link_program(len(self._poses), model.nlight + 1)
        self._uniforms = {
            name: GL.glGetUniformLocation(self._program, name)
            for name in ("poses", "view_projection", "eye", "light_dirs", "light_diffuse", "ambient")
        }
        self._buffers = _upload(vertices, indices)
        self._framebuffer, self._renderbuffers = _framebuffer(size)
        GL.glViewport(0, 0, size, size)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glEnable(GL.GL_CULL_FACE)  # every shape is closed and wound outwards (the floor is seen from above)
        GL.glClearColor(*sky_color(model), 1.0)
        ambient = model.vis.headlight.ambient[0] + model.light_ambient[:, 0].sum()
        GL.glUniform1f(self._uniforms["ambient"], float(ambient))
        diffuse = [model.vis.headlight.diffuse[0] * model.vis.headlight.active] + list(model.light_diffuse[:, 0] * model.light_active)
        GL.glUniform1fv(self._uniforms["light_diffuse"], len(diffuse), np.array(diffuse, np.float32))
        atexit.register(self.close)  # free the GL context before EGL itself is torn down at exit

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._context.make_current()
        n = len(self.geoms)
        self._poses[:n, :, :3], self._poses[:n, :, 3] = data.geom_xmat[self.geoms].reshape(-1, 3, 3), data.geom_xpos[self.geoms]
        self._poses[n:, :, :3], self._poses[n:, :, 3] = data.site_xmat[self.sites].reshape(-1, 3, 3), data.site_xpos[self.sites]
        GL_2_0.glUniform4fv(self._uniforms["poses"], 3 * len(self._poses), self._poses.ctypes.data_as(FLOATS))
        if not (self._static_view and self._view_set):
            self._set_view(data)
        GL_1_0.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
        GL_1_1.glDrawElements(GL.GL_TRIANGLES, self.num_indices, GL.GL_UNSIGNED_INT, None)
        GL_1_0.glReadPixels(0, 0, self.size, self.size, GL.GL_RGB, GL.GL_UNSIGNED_BYTE, self._read.ctypes.data_as(ctypes.c_void_p))
        return np.ascontiguousarray(self._read[:, ::-1] if self.flip else self._read[::-1])  # read bottom row first

    def _set_view(self, data: mujoco.MjData) -> None:
        """The camera's and lights' uniforms. A world-fixed camera lit by world-fixed lights sets them once
        (every corner camera): its frames are the same bits either way, ~50 us sooner each."""
        GL.glUniformMatrix4fv(
            self._uniforms["view_projection"], 1, True, view_projection(self.model, data, self.camera_id).astype(np.float32)
        )
        GL.glUniform3fv(self._uniforms["eye"], 1, data.cam_xpos[self.camera_id].astype(np.float32))
        headlight = data.cam_xmat[self.camera_id].reshape(3, 3) @ np.array([0.0, 0.0, -1.0])  # along the view
        directions = np.vstack([headlight, data.light_xdir]).astype(np.float32)
        GL.glUniform3fv(self._uniforms["light_dirs"], len(directions), directions)
        self._view_set = bool(data.cam_xmat[self.camera_id].any())  # not before MuJoCo has placed the camera

    def close(self) -> None:
        if self._context is not None:
            self._context.make_current()
            GL.glDeleteFramebuffers(1, [self._framebuffer])
            GL.glDeleteRenderbuffers(len(self._renderbuffers), self._renderbuffers)
            GL.glDeleteBuffers(len(self._buffers) - 1, self._buffers[1:])
            GL.glDeleteVertexArrays(1, [self._buffers[0]])
            GL.glDeleteProgram(self._program)
            self._context.free()
            self._context = None
        atexit.unregister(self.close)


def _link_program(num_shapes: int, num_lights: int) -> int:
    def compile_shader(source: str, kind) -> int:
        shader = GL.glCreateShader(kind)
        GL.glShaderSource(shader, source.replace("NUM_SHAPES", str(num_shapes)).replace("NUM_LIGHTS", str(num_lights)))
        GL.glCompileShader(shader)
        if not GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS):
            raise RuntimeError(f"shader compilation failed: {GL.glGetShaderInfoLog(shader)}")
        return shader

    program = GL.glCreateProgram()
    shaders = [compile_shader(VERTEX_SHADER, GL.GL_VERTEX_SHADER), compile_shader(FRAGMENT_SHADER, GL.GL_FRAGMENT_SHADER)]
    for shader in shaders:
        GL.glAttachShader(program, shader)
    GL.glLinkProgram(program)
    if not GL.glGetProgramiv(program, GL.GL_LINK_STATUS):
        raise RuntimeError(f"shader linking failed: {GL.glGetProgramInfoLog(program)}")
    for shader in shaders:
        GL.glDeleteShader(shader)
    GL.glUseProgram(program)
    return program


def _upload(vertices: np.ndarray, indices: np.ndarray) -> list[int]:
    vertex_array = GL.glGenVertexArrays(1)
    GL.glBindVertexArray(vertex_array)
    vertex_buffer, index_buffer = GL.glGenBuffers(2)
    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, vertex_buffer)
    GL.glBufferData(GL.GL_ARRAY_BUFFER, vertices.nbytes, vertices, GL.GL_STATIC_DRAW)
    GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, index_buffer)
    GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, indices.nbytes, indices, GL.GL_STATIC_DRAW)
    stride = vertices.shape[1] * 4
    for location, (offset, width) in enumerate(((0, 3), (3, 3), (6, 3), (9, 1))):  # position, normal, colour, slot
        GL.glEnableVertexAttribArray(location)
        GL.glVertexAttribPointer(location, width, GL.GL_FLOAT, False, stride, ctypes.c_void_p(offset * 4))
    return [vertex_array, vertex_buffer, index_buffer]


def _framebuffer(size: int) -> tuple[int, list[int]]:
    framebuffer = GL.glGenFramebuffers(1)
    GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, framebuffer)
    renderbuffers = list(GL.glGenRenderbuffers(2))
    for renderbuffer, attachment, storage in zip(
        renderbuffers, (GL.GL_COLOR_ATTACHMENT0, GL.GL_DEPTH_ATTACHMENT), (GL.GL_RGBA8, GL.GL_DEPTH_COMPONENT24), strict=True
    ):
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, renderbuffer)
        GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, storage, size, size)
        GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, attachment, GL.GL_RENDERBUFFER, renderbuffer)
    if GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER) != GL.GL_FRAMEBUFFER_COMPLETE:
        raise RuntimeError("could not create the offscreen framebuffer")
    return framebuffer, renderbuffers
