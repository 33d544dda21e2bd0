"""The uv-image: the model rasterized with its parameters as colours (paper §4.1).

The paper renders the model "using Gouraud shading (*without* lighting effects or
antialiasing) ... as a polygon mesh whose vertices are colored (R, G, B) = (u, v, ID)", over a
black background where ID 0 is reserved (§4.1, Figure 3b). Silhouette detection then compares
neighbouring pixels, deciding which of two is closer with the depth buffer (CLASSIFY, steps
2-3). celtex renders the same image as separate float32 passes, one sample at each pixel
centre, interpolated perspective-correct, never antialiased (DESIGN.md: data passes are
never blended across silhouettes):

=======  ===============  ==============================================  ==========
pass     shape            value                                           background
=======  ===============  ==============================================  ==========
``u``    (H, W) float32   parameter u (``primvars:st`` s)                 0
``v``    (H, W) float32   parameter v (``primvars:st`` t)                 0
``id``   (H, W) float32   texture id of the covering mesh (>= 1)          0
``Z``    (H, W) float32   camera depth, positive in front                 +inf
``P``    (H, W, 3) f32    world position of the visible surface point     0
``face`` (H, W) float32   original USD face index of the covering polygon -1
=======  ===============  ==============================================  ==========

A pixel is *covered* (§4.1) exactly where ``id > 0``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from contextlib import ExitStack

import numpy as np

from celtex.graph.declare import NodeType, Output, Param
from celtex.nodes.camera import Camera
from celtex.nodes.gl import (
    camera_space_points,
    check_target_size,
    gl_context,
    owned,
    projection_uniform,
    read_attachment,
)
from celtex.nodes.kinds import UV_IMAGE
from celtex.nodes.mesh import TriMesh, border_labels
from celtex.nodes.node_io import BORDERS, PERIODIC_U, PERIODIC_V, shot_camera, shot_mesh, write_passes

UV_PASSES = ("u", "v", "id", "Z", "P", "face")

_FLOAT32_EXACT = 1 << 24  # ids and face indices are whole numbers stored in float32

_VERTEX_SHADER = """
#version 330
uniform mat4 projection;
in vec3 in_camera;
in vec3 in_world;
in vec2 in_st;
out vec2 st;
out vec3 world;
out float depth;
void main() {
    gl_Position = projection * vec4(in_camera, 1.0);
    st = in_st;
    world = in_world;
    depth = -in_camera.z;
}
"""

_FRAGMENT_SHADER = """
#version 330
in vec2 st;
in vec3 world;
in float depth;
layout(location = 0) out vec4 out_st_depth;
layout(location = 1) out vec4 out_world;
layout(location = 2) out int out_triangle;
void main() {
    out_st_depth = vec4(st, depth, 1.0);
    out_world = vec4(world, 1.0);
    out_triangle = gl_PrimitiveID + 1;  // 0 is the cleared background
}
"""


def render_uv_image(
    meshes: TriMesh | Sequence[tuple[TriMesh, int]], camera: Camera, *, texture_id: int = 1
) -> dict[str, np.ndarray]:
    """Rasterize the uv-image of one or more meshes seen by ``camera`` (paper §4.1).

    Parameters
    ----------
    meshes : TriMesh or sequence of (TriMesh, int)
        One mesh (given ``texture_id``) or several, each with its own texture id >= 1
        (ids may repeat: the id names the texture, §4.1). All are z-buffered together.
    camera : Camera
        The shot camera; the image is ``camera.width`` x ``camera.height`` pixels.
    texture_id : int
        The id of a single mesh passed alone.

    Returns
    -------
    dict of str to ndarray
        The passes of :data:`UV_PASSES`, float32, (H, W) or (H, W, 3) for ``P``, in image
        space (row 0 at the top). A view that sees nothing is valid: ``id`` is 0 everywhere.

    Raises
    ------
    ValueError
        For a texture id that is not an integer in [1, 2**24), a face index of 2**24 or
        more (float32 could not hold it exactly), or an image too large for the context.
    """
    pairs = [(meshes, texture_id)] if isinstance(meshes, TriMesh) else list(meshes)
    for mesh, mesh_id in pairs:
        if not isinstance(mesh, TriMesh):
            raise TypeError(f"expected TriMesh or (TriMesh, id) pairs, got {type(mesh).__name__}")
        if int(mesh_id) != mesh_id or not 1 <= mesh_id < _FLOAT32_EXACT:
            raise ValueError(f"texture ids must be integers in [1, 2**24) (0 is the background), got {mesh_id!r}")
        if len(mesh.face_index) and mesh.face_index.max() >= _FLOAT32_EXACT:
            raise ValueError(f"face indices must stay below 2**24 to be exact in float32, got {mesh.face_index.max()}")
    width, height = camera.width, camera.height
    check_target_size(width, height)

    no_triangles = [np.zeros(0, np.int64)]
    triangle_id = np.concatenate([np.full(len(m.triangles), i, np.int64) for m, i in pairs] or no_triangles)
    triangle_face = np.concatenate([m.face_index for m, _ in pairs] or no_triangles)
    st_depth, world, triangle = rasterize([m for m, _ in pairs], camera)

    covered = triangle > 0
    hit = triangle[covered] - 1
    zero = np.float32(0.0)
    passes = {
        "u": np.where(covered, st_depth[..., 0], zero),
        "v": np.where(covered, st_depth[..., 1], zero),
        "id": np.zeros((height, width), np.float32),
        "Z": np.where(covered, st_depth[..., 2], np.float32(np.inf)),
        "P": np.where(covered[..., None], world[..., :3], zero),
        "face": np.full((height, width), -1.0, np.float32),
    }
    passes["id"][covered] = triangle_id[hit]
    passes["face"][covered] = triangle_face[hit]
    return {name: np.ascontiguousarray(passes[name]) for name in UV_PASSES}


def rasterize(meshes: list[TriMesh], camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw all meshes in one z-buffered call; read back (u, v, Z), P and triangle index + 1.

    The triangle index is ``gl_PrimitiveID`` of the single draw over the concatenated
    meshes, so it indexes the concatenated triangle list exactly (an integer target, never
    interpolated); 0 marks an uncovered pixel. One sample at each pixel centre; the data
    passes of the warped model (``celtex.nodes.aovs``) are drawn by it too.
    """
    ctx = gl_context()
    width, height = camera.width, camera.height
    with ExitStack() as resources:
        own = functools.partial(owned, resources)
        st_depth_target = own(ctx.texture((width, height), 4, dtype="f4"))
        world_target = own(ctx.texture((width, height), 4, dtype="f4"))
        triangle_target = own(ctx.texture((width, height), 1, dtype="i4"))
        depth_target = own(ctx.depth_texture((width, height)))
        framebuffer = own(ctx.framebuffer([st_depth_target, world_target, triangle_target], depth_target))
        framebuffer.use()
        framebuffer.viewport = (0, 0, width, height)
        framebuffer.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)  # zero bits are integer 0 too
        if any(len(m.triangles) for m in meshes):
            offsets = np.cumsum([0] + [len(m.points) for m in meshes[:-1]])
            vertices = np.concatenate([
                np.column_stack([camera_space_points(camera, m.points), m.points, m.st]) for m in meshes
            ]).astype(np.float32)
            indices = np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)]).astype(np.int32)
            program = _program()
            program["projection"].write(projection_uniform(camera))
            vbo = own(ctx.buffer(vertices.tobytes()))
            ibo = own(ctx.buffer(indices.tobytes()))
            vao = own(ctx.vertex_array(
                program, [(vbo, "3f 3f 2f", "in_camera", "in_world", "in_st")], ibo, index_element_size=4
            ))
            ctx.disable(ctx.CULL_FACE | ctx.BLEND)
            ctx.enable(ctx.DEPTH_TEST)
            ctx.depth_func = "<"
            vao.render()
        st_depth = read_attachment(framebuffer, 0, 4)
        world = read_attachment(framebuffer, 1, 4)
        triangle = read_attachment(framebuffer, 2, 1, dtype="i4")[..., 0]
    return st_depth, world, triangle


@functools.cache
def _program():
    """The uv-image shader program, compiled once in the process's (cached) context."""
    return gl_context().program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)


class UvRenderNode(NodeType):
    """The uv-image of the model seen by the shot camera at the frame (§4.1)."""

    name = "uv_render"
    version = 1
    doc = "Rasterize the model with (u, v, id) as colours, plus depth Z, world position P and face index (§4.1)."
    params = (
        Param("model", "prim", None, "the UsdGeom.Mesh with primvars:st"),
        Param("camera", "prim", None, "the shot's UsdGeom.Camera"),
        Param("st_primvar", "token", "st", "the mesh's texture-coordinate primvar", animatable=False),
        Param("texture_id", "int", 1, "the model's texture id (0 is the background)", range=(1, None), animatable=False),
    )
    outputs = (Output("uv", UV_IMAGE, "passes u, v, id, Z, P.x, P.y, P.z, face (schemas/files/uv_render.md)"),)

    def compute(self, ctx) -> None:
        mesh = shot_mesh(ctx, ctx.params["model"], st_primvar=ctx.params["st_primvar"])
        camera = shot_camera(ctx, ctx.params["camera"])
        passes = render_uv_image(mesh, camera, texture_id=ctx.params["texture_id"])
        attributes = {PERIODIC_U: int(mesh.periodic_u), PERIODIC_V: int(mesh.periodic_v),
                      BORDERS: ",".join(border_labels(mesh))}
        write_passes(ctx.output("uv"), passes, attributes)
