"""The ST-map: the warped model's texture coordinates per pixel, for a compositor (issue 16).

A compositor's STMap node (Nuke's STMap, Fusion's Texture, OpenImageIO's
``ImageBufAlgo.st_warp``) re-textures an image by looking every pixel up in a texture at the
(s, t) an ST-map holds there. Given celtex's ST-map a compositor can put any texture on the
warped character without celtex, or re-time and re-grade the texture alone.

The map holds the st of the surface the render shows at each pixel centre (one sample,
never blended across a silhouette, like the uv-image of §4.1, from which it is made): R = s,
G = t, B = 0, float, *not* premultiplied, colour space ``data`` (values, not colours), and A
= the render's coverage, so the beauty's antialiased edge comes with it. st (0, 0) is the
texture's bottom-left corner (USD's, and Nuke's STMap's, convention; ``st_warp`` needs
``flip_t``). A pixel the render covers partly but whose centre misses the surface takes the
st of the nearest covered pixel centre, so a filtered lookup at the edge reads the texture
at the edge, not at st (0, 0).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.imageio import ImageReadError, read_image, write_exr
from celtex.nodes.kinds import BEAUTY, MESH_OVER, STMAP
from celtex.nodes.node_io import shot_camera, shot_mesh
from celtex.nodes.render import stage_with_warp
from celtex.nodes.uv_render import render_uv_image

STMAP_CHANNELS = ("R", "G", "B", "A")


def st_map(uv: dict[str, np.ndarray], coverage: np.ndarray) -> np.ndarray:
    """The ST-map (H, W, 4) float32 of a uv-image's ``u``, ``v``, ``id`` passes and a coverage (H, W).

    R, G = (s, t) at each covered pixel centre, extended to the nearest covered centre where
    the centre is not covered; B = 0; A = ``coverage``. All zero where nothing is covered.
    """
    covered = uv["id"] > 0
    if coverage.shape != covered.shape:
        raise ValueError(f"coverage is {coverage.shape}, the uv-image {covered.shape}")
    out = np.zeros(covered.shape + (4,), np.float32)
    out[..., 3] = coverage
    if not covered.any():
        return out
    _, (rows, cols) = distance_transform_edt(~covered, return_indices=True)
    out[..., 0], out[..., 1] = uv["u"][rows, cols], uv["v"][rows, cols]
    out[~covered & (coverage <= 0), :3] = 0.0
    return out


class StMapNode(NodeType):
    """The warped model's st per pixel as an ST-map EXR, for a compositor's STMap node."""

    name = "stmap"
    version = 1
    doc = "The warped model's texture coordinates per pixel (R = s, G = t, A = coverage) for a compositor's STMap."
    inputs = (Input("mesh", MESH_OVER, "the warped mesh layer from warp (an over of the model's points)"),
              Input("beauty", BEAUTY, "the render of that mesh, whose A is the map's coverage"))
    params = (
        Param("model", "prim", None, "the UsdGeom.Mesh the warp moved"),
        Param("camera", "prim", None, "the shot's UsdGeom.Camera"),
        Param("st_primvar", "token", "st", "the mesh's texture-coordinate primvar", animatable=False),
    )
    outputs = (Output("stmap", STMAP, "R = s, G = t, B = 0, A = coverage, float, data (schemas/files/stmap.md)"),)

    def compute(self, ctx) -> None:
        p = ctx.params
        (warp_layer,), (beauty_path,) = ctx.inputs["mesh"], ctx.inputs["beauty"]
        mesh = shot_mesh(ctx, p["model"], stage=stage_with_warp(ctx.stage(), warp_layer), st_primvar=p["st_primvar"])
        camera = shot_camera(ctx, p["camera"])
        try:
            coverage = read_image(beauty_path).channel("A")
        except (ImageReadError, ValueError) as exc:
            raise BadInput(f"cannot read the render's coverage: {exc}", file=str(beauty_path)) from None
        if coverage.shape != (camera.height, camera.width):
            raise BadInput(f"the render is {coverage.shape[1]}x{coverage.shape[0]}, the camera "
                           f"{camera.width}x{camera.height}", file=str(beauty_path))
        stmap = st_map(render_uv_image(mesh, camera), coverage)
        write_exr(ctx.output("stmap"), stmap, STMAP_CHANNELS, attributes={"oiio:ColorSpace": "data"})
