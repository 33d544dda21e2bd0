"""Motion vectors of the warped model: where each pixel's surface point is on the frames before
and after (issue 16), so a compositor can add motion blur (Nuke's VectorBlur) or retime.

For each pixel whose centre sees the warped model at frame N, the uv-image's rasterizer
(``uv_render.rasterize``) gives the triangle and the surface point there; its barycentric
weights on that triangle's points name the same point of the surface at any frame, since the
warp (§5) moves the model's points and keeps its topology. That point is taken to the warped
model of frame N-1 and of N+1 and projected through the shot camera of that frame, so the
camera's own motion is in the vectors too:

=============================  ======================================================
channel                        value (pixels, celtex image space: x right, **y down**)
=============================  ======================================================
``forward.u``, ``forward.v``   where the point is at N+1 minus where it is at N
``backward.u``, ``backward.v`` where the point is at N-1 minus where it is at N
``A``                          the render's coverage
=============================  ======================================================

A ball moving 28 pixels right a frame has ``forward.u`` = 28 and ``backward.u`` = -28. Nuke's
image y is up: there ``forward.v`` and ``backward.v`` are negated (an Expression node), u is
as it is. The vectors are data (never antialiased across a silhouette, like the AOVs): a pixel
the render covers partly but whose centre misses the model takes the nearest seen centre's
(:func:`celtex.nodes.aovs.extend_to_coverage`); 0 where nothing is covered. On the shot's
first frame there is no frame before: the backward vectors are 0 (and the forward ones on its
last). A point behind the neighbour frame's camera has no place in its image: 0 there too,
and the node warns.
"""

from __future__ import annotations

import numpy as np

from celtex.graph.declare import Input, NodeType, Output
from celtex.graph.errors import BadInput
from celtex.nodes.aovs import WARPED_MODEL_INPUTS, barycentric, read_warped_model, extend_to_coverage
from celtex.nodes.camera import Camera
from celtex.nodes.imageio import write_exr
from celtex.nodes.kinds import MESH_OVER, MOTION_VECTORS
from celtex.nodes.mesh import TriMesh
from celtex.nodes.node_io import shot_camera, shot_mesh
from celtex.nodes.render import WARPED_MODEL_PARAMS, stage_with_warp
from celtex.nodes.uv_render import rasterize

MOTION_CHANNELS = ("forward.u", "forward.v", "backward.u", "backward.v", "A")


def _points_by_source(mesh: TriMesh) -> np.ndarray:
    """The mesh's points by original USD point (seam copies share one place)."""
    out = np.empty((mesh.n_source_points, 3))
    out[mesh.source_point] = mesh.points
    return out


def motion_vectors(mesh: TriMesh, camera: Camera, coverage: np.ndarray, *,
                   previous: tuple[TriMesh, Camera] | None = None,
                   following: tuple[TriMesh, Camera] | None = None) -> tuple[np.ndarray, dict[str, int]]:
    """The motion vectors (H, W, 5) float32, channels :data:`MOTION_CHANNELS`, of ``mesh``
    seen by ``camera``, to the same model (the same USD points: its ``source_point``) and the
    camera of the frame before (``previous``) and after (``following``); None for a frame that
    is not there gives 0. Also, per direction, how many seen pixels' points lie behind that
    frame's camera (0 there).

    Raises
    ------
    ValueError
        If a neighbour's model has another number of points.
    """
    if coverage.shape != (camera.height, camera.width):
        raise ValueError(f"coverage is {coverage.shape}, the camera {(camera.height, camera.width)}")
    _, world, triangle = rasterize([mesh], camera)
    seen = triangle > 0
    values = np.zeros(seen.shape + (4,), np.float32)
    behind = {"forward": 0, "backward": 0}
    if seen.any():
        hit = mesh.source_point[mesh.triangles[triangle[seen] - 1]]  # (n, 3) USD points of each pixel's triangle
        here_points = _points_by_source(mesh)
        weights = barycentric(world[seen][:, :3].astype(np.float64), *(here_points[hit[:, k]] for k in range(3)))
        here, _ = camera.project(np.einsum("nk,nkd->nd", weights, here_points[hit]))
        for name, channels, neighbour in (("forward", slice(0, 2), following), ("backward", slice(2, 4), previous)):
            if neighbour is None:
                continue
            other, other_camera = neighbour
            if other.n_source_points != mesh.n_source_points:
                raise ValueError(f"the model has {mesh.n_source_points} points here and {other.n_source_points} "
                                 f"on the {name} frame: motion vectors need the same points")
            there, depth = other_camera.project(np.einsum("nk,nkd->nd", weights, _points_by_source(other)[hit]))
            ahead = depth > 0
            behind[name] = int(np.count_nonzero(~ahead))
            values[seen, channels] = np.where(ahead[:, None], there - here, 0.0)
    out = np.zeros(seen.shape + (len(MOTION_CHANNELS),), np.float32)
    out[..., :4] = extend_to_coverage(values, seen, coverage)
    out[..., 4] = coverage
    return out, behind


class MotionVectorsNode(NodeType):
    """The warped model's screen-space motion to the frames before and after, for motion blur."""

    name = "motion_vectors"
    version = 1
    doc = ("The warped model's per-pixel motion to the frame before and after, in pixels (forward.u/v, "
           "backward.u/v, y down), for a compositor's motion blur.")
    inputs = (*WARPED_MODEL_INPUTS,
              Input("previous_mesh", MESH_OVER, "the same warp's mesh layer, read at the frame before", frame_offset=-1),
              Input("next_mesh", MESH_OVER, "the same warp's mesh layer, read at the frame after", frame_offset=1))
    params = WARPED_MODEL_PARAMS
    outputs = (Output("vectors", MOTION_VECTORS,
                      "forward.u/v, backward.u/v in pixels (y down), A = coverage, float, data (schemas/files/motion_vectors.md)"),)

    def compute(self, ctx) -> None:
        p = ctx.params
        mesh, camera, coverage = read_warped_model(ctx)
        neighbours = {}
        for name, offset in (("previous_mesh", -1), ("next_mesh", 1)):
            if ctx.inputs[name]:  # empty outside the shot's frames
                (layer,) = ctx.inputs[name]
                at = ctx.frame + offset
                other = shot_mesh(ctx, p["model"], stage=stage_with_warp(ctx.stage(), layer), st_primvar=p["st_primvar"],
                                  frame=at)
                neighbours[name] = (other, shot_camera(ctx, p["camera"], frame=at))
        try:
            vectors, behind = motion_vectors(mesh, camera, coverage, previous=neighbours.get("previous_mesh"),
                                             following=neighbours.get("next_mesh"))
        except ValueError as exc:
            raise BadInput(str(exc)) from None
        for direction, count in behind.items():
            if count:
                at = ctx.frame + (1 if direction == "forward" else -1)
                ctx.warn(f"{count} pixels' surface points are behind the camera at frame {at:g}: "
                         f"their {direction} vectors are 0")
        write_exr(ctx.output("vectors"), vectors, MOTION_CHANNELS, attributes={"oiio:ColorSpace": "data"})
