"""The warped model's data passes for a compositor: an ST-map and AOVs (issue 16, paper §9.1).

**The ST-map.** A compositor's STMap node (Nuke's STMap, Fusion's Texture, OpenImageIO's
``ImageBufAlgo.st_warp``) re-textures an image by looking every pixel up in a texture at the
(s, t) an ST-map holds there: given celtex's, a compositor puts any texture on the warped
character without celtex, or re-times and re-grades the texture alone. R = s, G = t, B = 0,
float, *not* premultiplied, colour space ``data``, and A = the render's coverage, so the
beauty's antialiased edge comes with it. st (0, 0) is the texture's bottom-left corner
(USD's, and Nuke's STMap's, convention; ``st_warp`` needs ``flip_t``). A pixel the render
covers partly but whose centre misses the surface takes the st of the nearest covered pixel
centre, so a filtered lookup at the edge reads the texture at the edge, not at st (0, 0).

**The AOVs.**
"Since we have a 3-D model for each cel, we can use it to shade the texture" (§9.1): with
the warped model's normals and positions per pixel a compositor relights the character,
adds rim light or fog, and picks it out by id. celtex writes them as one EXR beside the
frame, its channels named in OpenEXR's ``layer.channel`` convention so that Nuke, Natron
and ``oiiotool --info -v`` list them as layers:

=========================  ============================================================
channel                    value at the pixel centre (one sample, never blended)
=========================  ============================================================
``A``                      the render's coverage (its antialiased alpha)
``Z``                      camera depth, positive in front; +inf where nothing is seen
``N.X``, ``N.Y``, ``N.Z``  unit normal in camera space, interpolated from the vertices'
``P.X``, ``P.Y``, ``P.Z``  position in camera space (scene units)
``st.s``, ``st.t``         texture coordinates (USD's: (0, 0) the texture's bottom-left)
``id``                     the layer's id (the node's ``layer_id``), 0 where nothing is seen
=========================  ============================================================

Camera space is USD's: right-handed, +X right, +Y up, the camera looking down -Z, so a
surface facing the camera has N.Z > 0 and every visible point P.Z < 0 (P.Z = -Z). Normals
are smooth: each vertex's is the area-weighted mean of its triangles' normals over every
point that coincides with it (a seam or a pole is one point, as for the silhouettes), then
interpolated across each triangle and renormalized. The passes are those of the
uv-image's rasterizer (``uv_render.rasterize``): data, never antialiased across a
silhouette (DESIGN.md).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.camera import Camera
from celtex.nodes.imageio import ImageReadError, read_image, write_exr
from celtex.nodes.kinds import AOVS, BEAUTY, MESH_OVER, STMAP
from celtex.nodes.mesh import TriMesh, weld_points
from celtex.nodes.node_io import shot_camera, shot_mesh
from celtex.nodes.render import WARPED_MODEL_PARAMS, stage_with_warp
from celtex.nodes.uv_render import rasterize

AOV_CHANNELS = ("A", "Z", "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "st.s", "st.t", "id")
STMAP_CHANNELS = ("R", "G", "B", "A")


def extend_to_coverage(values: np.ndarray, seen: np.ndarray, coverage: np.ndarray) -> np.ndarray:
    """``values`` (H, W, C) of the pixels whose centre sees the surface (``seen``, (H, W)),
    given to every pixel the render covers partly but whose centre misses it (``coverage`` > 0):
    the value of the nearest seen centre, so a pass multiplied or looked up at the antialiased
    edge takes the surface's value there, not the background's. 0 where neither."""
    out = np.where(seen[..., None], values, 0).astype(np.float32)
    if not seen.any():
        return out
    _, (rows, cols) = distance_transform_edt(~seen, return_indices=True)
    edge = ~seen & (coverage > 0)
    out[edge] = values[rows[edge], cols[edge]]
    return out


def st_map(uv: dict[str, np.ndarray], coverage: np.ndarray) -> np.ndarray:
    """The ST-map (H, W, 4) float32 of a uv-image's ``u``, ``v``, ``id`` passes and a coverage (H, W).

    R, G = (s, t) at each covered pixel centre, extended to the nearest covered centre where
    the centre is not covered (:func:`extend_to_coverage`); B = 0; A = ``coverage``. All zero
    where nothing is covered.
    """
    covered = uv["id"] > 0
    if coverage.shape != covered.shape:
        raise ValueError(f"coverage is {coverage.shape}, the uv-image {covered.shape}")
    out = np.zeros(covered.shape + (4,), np.float32)
    out[..., :2] = extend_to_coverage(np.stack([uv["u"], uv["v"]], axis=-1), covered, coverage)
    out[..., 3] = coverage
    return out


def vertex_normals(mesh: TriMesh) -> np.ndarray:
    """Unit normals (V, 3), world space: the area-weighted sum of the triangles' counter-clockwise
    normals at each welded point (coincident points share one), 0 for a point on no triangle."""
    _, welded = weld_points(mesh.points)
    corners = mesh.points[mesh.triangles]
    area_normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])  # 2 x area
    total = np.zeros((welded.max() + 1 if len(welded) else 0, 3))
    for k in range(3):
        np.add.at(total, welded[mesh.triangles[:, k]], area_normal)
    normals = total[welded]
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def barycentric(P: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Barycentric weights (n, 3) of points P (n, 3) on triangles (a, b, c), each (n, 3)."""
    v0, v1, v2 = b - a, c - a, P - a
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((v0, v0), (v0, v1), (v1, v1)))
    d20, d21 = np.einsum("ij,ij->i", v2, v0), np.einsum("ij,ij->i", v2, v1)
    det = d00 * d11 - d01 * d01
    det = np.where(det > 0, det, 1.0)  # a degenerate triangle is never rasterized
    wb, wc = (d11 * d20 - d01 * d21) / det, (d00 * d21 - d01 * d20) / det
    return np.column_stack([1.0 - wb - wc, wb, wc])


def data_passes(mesh: TriMesh, camera: Camera, coverage: np.ndarray, *, layer_id: int = 1) -> np.ndarray:
    """The AOVs (H, W, 11) float32 of ``mesh`` seen by ``camera``, channels :data:`AOV_CHANNELS`.

    ``coverage`` (H, W) is the render's alpha, stored as ``A``.
    """
    if coverage.shape != (camera.height, camera.width):
        raise ValueError(f"coverage is {coverage.shape}, the camera {(camera.height, camera.width)}")
    st_depth, world, triangle = rasterize([mesh], camera)
    covered = triangle > 0
    out = np.zeros((camera.height, camera.width, len(AOV_CHANNELS)), np.float32)
    out[..., 0] = coverage
    out[..., 1] = np.inf
    if covered.any():
        hit = mesh.triangles[triangle[covered] - 1]
        P = world[covered][:, :3].astype(np.float64)
        weights = barycentric(P, *(mesh.points[hit[:, k]] for k in range(3)))
        normal = np.einsum("nk,nkd->nd", weights, vertex_normals(mesh)[hit])
        normal = normal @ camera.world_to_camera[:3, :3].T
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        out[covered, 1] = st_depth[covered][:, 2]
        out[covered, 2:5] = normal
        out[covered, 5:8] = camera.to_camera_space(P)
        out[covered, 8:10] = st_depth[covered][:, :2]
        out[covered, 10] = layer_id
    return out


#: The inputs of a node that reads the warped model and its render's coverage (stmap, aovs, motion_vectors).
WARPED_MODEL_INPUTS = (Input("mesh", MESH_OVER, "the warped mesh layer from warp (an over of the model's points)"),
                       Input("beauty", BEAUTY, "the render of that mesh, whose A is the passes' coverage"))


def read_warped_model(ctx) -> tuple[TriMesh, Camera, np.ndarray]:
    """The warped mesh, the camera and the render's coverage of a node with the inputs above."""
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
    return mesh, camera, coverage


class StMapNode(NodeType):
    """The warped model's st per pixel as an ST-map EXR, for a compositor's STMap node."""

    name = "stmap"
    version = 1
    doc = "The warped model's texture coordinates per pixel (R = s, G = t, A = coverage) for a compositor's STMap."
    inputs = WARPED_MODEL_INPUTS
    params = WARPED_MODEL_PARAMS
    outputs = (Output("stmap", STMAP, "R = s, G = t, B = 0, A = coverage, float, data (schemas/files/stmap.md)"),)

    def compute(self, ctx) -> None:
        mesh, camera, coverage = read_warped_model(ctx)
        st_depth, _, triangle = rasterize([mesh], camera)
        uv = {"u": st_depth[..., 0], "v": st_depth[..., 1], "id": (triangle > 0).astype(np.float32)}
        write_exr(ctx.output("stmap"), st_map(uv, coverage), STMAP_CHANNELS, attributes={"oiio:ColorSpace": "data"})


class AovsNode(NodeType):
    """The warped model's normals, positions, st, depth and id per pixel (§9.1), one EXR beside the frame."""

    name = "aovs"
    version = 1
    doc = "The warped model's data passes (N, P in camera space, st, Z, id, A) as named EXR layers (§9.1)."
    inputs = WARPED_MODEL_INPUTS
    params = (*WARPED_MODEL_PARAMS,
              Param("layer_id", "int", 1, "the id written where this layer is seen (0 is the background)",
                    range=(1, (1 << 24) - 1), animatable=False))
    outputs = (Output("aovs", AOVS, "A, Z, N.*, P.* (camera space), st.s, st.t, id, float (schemas/files/aovs.md)"),)

    def compute(self, ctx) -> None:
        mesh, camera, coverage = read_warped_model(ctx)
        passes = data_passes(mesh, camera, coverage, layer_id=ctx.params["layer_id"])
        write_exr(ctx.output("aovs"), passes, AOV_CHANNELS, attributes={"oiio:ColorSpace": "data"})
