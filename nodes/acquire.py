"""Texture acquisition: the warp run in reverse, from a photograph to a texture map (paper §9.3).

"The same method can be used to acquire textures from photographs" (§9.3): a crude model
posed so that its projection resembles the photographed object, warped onto markers drawn
along the object's outline and edges, says for every point of the surface where the
photograph sees it. Read back through the model's parameterization, the photograph becomes
the model's texture map.

For each texel of a ``width`` x ``height`` texture (st (0, 0) its bottom-left corner, USD's
convention, as the render reads it), :func:`acquire_texture` finds the surface point of the
warped mesh with that st (the mesh rasterized in st space, one sample at each texel centre,
by the uv-image's rasterizer; barycentric weights in st are those in 3-D, st being affine on
a triangle), projects it through the camera and, where the photograph sees *that* point —
the uv-image of the warped mesh shows the same face there, or one at the same depth within
``depth_tolerance`` — samples the photograph bilinearly. Elsewhere (hidden, behind the
model's other side, or outside the picture) the texel is left transparent: alpha 0, a hole
for the artist to paint, never a guess.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.ndimage import map_coordinates

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.camera import Camera
from celtex.nodes.colour import OCIO_CONFIG
from celtex.nodes.imageio import read_image, write_exr
from celtex.nodes.kinds import MESH_OVER, TEXTURE
from celtex.nodes.mesh import TriMesh
from celtex.nodes.node_io import shot_camera, shot_mesh
from celtex.nodes.render import WARPED_MODEL_PARAMS, read_colour_image, stage_with_warp
from celtex.nodes.uv_render import rasterize, render_uv_image


def st_space_camera(width: int, height: int) -> Camera:
    """An orthographic camera that shows the unit square z = 0 of st space (s right, t up) as
    a ``width`` x ``height`` image: texel (i, j) is st ((i + 1/2) / width, 1 - (j + 1/2) / height)."""
    view = np.eye(4)
    view[:3, 3] = [-0.5, -0.5, -1.0]  # the square's centre 1 in front of the eye
    projection = np.diag([2.0, 2.0, -1.0, 1.0])  # camera z in [-2, 0] to NDC z in [1, -1]
    projection[2, 3] = -1.0
    return Camera(world_to_camera=view, projection=projection, width=int(width), height=int(height))


def _st_barycentric(st: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Barycentric weights (n, 3) of points st (n, 2) in triangles with st corners (n, 3, 2)."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    v0, v1, v2 = b - a, c - a, st - a
    det = v0[:, 0] * v1[:, 1] - v0[:, 1] * v1[:, 0]
    det = np.where(det != 0, det, 1.0)  # a triangle flat in st is never rasterized
    wb = (v2[:, 0] * v1[:, 1] - v2[:, 1] * v1[:, 0]) / det
    wc = (v0[:, 0] * v2[:, 1] - v0[:, 1] * v2[:, 0]) / det
    return np.column_stack([1.0 - wb - wc, wb, wc])


def acquire_texture(photo: np.ndarray, mesh: TriMesh, camera: Camera, width: int, height: int, *,
                    depth_tolerance: float = 0.01) -> np.ndarray:
    """The texture (height, width, 4) float32 that ``photo`` (H, W, C) shows on ``mesh`` (the
    warped model, seen by ``camera``): straight colour, alpha 1 where the photograph sees the
    texel's surface point and 0 where it does not.

    ``depth_tolerance`` is relative: a texel's point counts as seen where the uv-image shows its
    face, or any surface within that fraction of its depth (a neighbouring face at an edge)."""
    photo = np.asarray(photo, np.float32)
    if photo.ndim != 3 or photo.shape[:2] != (camera.height, camera.width):
        raise ValueError(f"the photograph is {photo.shape}, the camera {camera.height}x{camera.width}")
    out = np.zeros((height, width, photo.shape[2] + 1), np.float32)
    flat = TriMesh(np.column_stack([mesh.st, np.zeros(len(mesh.st))]), mesh.triangles, mesh.st, mesh.face_index,
                   mesh.source_point)
    _, _, triangle = rasterize([flat], st_space_camera(width, height))
    texel = triangle > 0
    if not texel.any():
        return out
    rows, cols = np.nonzero(texel)
    st = np.column_stack([(cols + 0.5) / width, 1.0 - (rows + 0.5) / height])
    hit = triangle[texel] - 1
    weights = _st_barycentric(st, mesh.st[mesh.triangles[hit]])
    P = np.einsum("nk,nkd->nd", weights, mesh.points[mesh.triangles[hit]])
    xy, depth = camera.project(P)
    uv = render_uv_image(mesh, camera)
    col, row = np.floor(xy[:, 0]).astype(int), np.floor(xy[:, 1]).astype(int)
    inside = (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height) & (depth > 0)
    r, c = np.clip(row, 0, camera.height - 1), np.clip(col, 0, camera.width - 1)
    same_face = uv["face"][r, c] == mesh.face_index[hit]
    same_depth = np.abs(uv["Z"][r, c] - depth) <= depth_tolerance * depth
    seen = inside & (uv["id"][r, c] > 0) & (same_face | same_depth)
    # pixel centres are at (i + 1/2, j + 1/2): map_coordinates counts from the first centre
    samples = np.stack([map_coordinates(photo[..., k], [xy[seen, 1] - 0.5, xy[seen, 0] - 0.5], order=1, mode="nearest")
                        for k in range(photo.shape[2])], axis=1)
    out[rows[seen], cols[seen], :-1] = samples
    out[rows[seen], cols[seen], -1] = 1.0
    return out


class AcquireNode(NodeType):
    """§9.3: the photograph read back through the warped model into its texture map."""

    name = "acquire"
    version = 1
    doc = "Texture acquisition (§9.3): a photograph read back through the warped model into a texture map."
    environment = (OCIO_CONFIG,)
    inputs = (Input("mesh", MESH_OVER, "the warped mesh layer from warp (the model warped onto the photograph)"),)
    params = (
        *WARPED_MODEL_PARAMS,
        Param("photo", "asset", "", "the photograph (the shot's resolution), its colour space from the file"),
        Param("photo_colourspace", "string", "auto",
              "the photograph's colour space: auto (what the file declares, as the render reads a texture) or an "
              "OCIO colour space name"),
        Param("width", "int", 1024, "the texture's width in texels", range=(1, 16384), animatable=False),
        Param("height", "int", 1024, "the texture's height in texels", range=(1, 16384), animatable=False),
        Param("depth_tolerance", "float", 0.01, "a texel's surface point is seen where the picture shows a surface "
              "within this fraction of its depth (or its own face)", range=(0.0, 1.0)),
    )
    outputs = (Output("texture", TEXTURE, "R, G, B straight ACEScg and A = seen, float (schemas/files/acquire.md)"),)

    def compute(self, ctx) -> None:
        p = ctx.params
        if not p["photo"]:
            raise BadInput("inputs:photo names no image")
        (warp_layer,) = ctx.inputs["mesh"]
        mesh = shot_mesh(ctx, p["model"], stage=stage_with_warp(ctx.stage(), warp_layer), st_primvar=p["st_primvar"])
        camera = shot_camera(ctx, p["camera"])
        _, photo = read_colour_image(p["photo"], p["photo_colourspace"], "photograph", "photo_colourspace")
        if photo.shape[:2] != (camera.height, camera.width):
            raise BadInput(f"the photograph is {photo.shape[1]}x{photo.shape[0]}, the shot "
                           f"{camera.width}x{camera.height}", file=p["photo"])
        texture = acquire_texture(photo, mesh, camera, p["width"], p["height"], depth_tolerance=p["depth_tolerance"])
        write_exr(ctx.output("texture"), texture, ("R", "G", "B", "A"), attributes={"oiio:ColorSpace": "ACEScg"})


def cmd_acquire(args) -> int:
    """``celtex acquire SHOT [--frame N] -o texture.exr``: the acquire node's texture of a frame."""
    import shutil

    from celtex.graph.cache import Cache
    from celtex.graph.evaluate import pull
    from celtex.graph.frames import FrameSpecError, select_frames
    from celtex.graph.shot import load_shot

    try:
        shot = load_shot(args.shot, cache_dir=args.cache)
        frame = select_frames(str(args.frame) if args.frame is not None else None, shot.frames[0], shot.frames[-1])[0]
        nodes = [path for path, node in shot.nodes.items() if node.type.name == AcquireNode.name]
        if len(nodes) != 1:
            raise BadInput(f"the shot {shot.path} has {len(nodes) or 'no'} acquire nodes"
                           + (": add one (schemas/files/acquire.md)" if not nodes else f" ({', '.join(nodes)}): one only"))
        (entry,) = pull(shot, frame, Cache(shot.cache_dir), nodes)[0].values()
    except (BadInput, FrameSpecError) as exc:
        print(f"celtex acquire: {exc}", file=sys.stderr)
        return 2
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(f".{out.name}.partial{out.suffix}")
    shutil.copyfile(entry.files["texture"], temporary)
    temporary.replace(out)
    seen = read_image(out).channel("A")
    print(f"wrote {out}: frame {frame}, {seen.mean():.1%} of the texture seen in the photograph (the rest transparent)")
    return 0
