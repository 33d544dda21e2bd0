"""The warp node: step (e), the depth-preserving warp of the model onto the drawing (paper §5, §6).

It reads the frame's model markers, drawing markers and marker pairs, assembles the pairs
(:mod:`celtex.nodes.warp_pairs`), warps the model's vertices (:mod:`celtex.nodes.warp_equations`,
made exact at the markers by :mod:`celtex.nodes.warp_exact`) and writes an over of the mesh's
points (schemas/files/warp.md).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.kinds import MARKERS, MESH_OVER

from .markers_layer import pair_problems, read_marker_layer, read_pairs
from .node_io import new_layer_stage, save_layer, shot_camera, shot_mesh
from .warp_equations import _diagonal, warp_mesh_points
from .warp_exact import conflicts
from .warp_pairs import frame_markers


class WarpNode(NodeType):
    """Step (e): the depth-preserving warp of the model onto the drawing (§5, §6)."""

    name = "warp"
    version = 3  # 2: exact at the markers (warp_exact) unless exact = false; 3: open pairs by their strokes' ends
    doc = "Warp the model in the image plane so its markers land on the drawing markers, keeping depth (§5, §6)."
    frame_varying = False
    inputs = (
        Input("model_markers", MARKERS, "model markers (from ghostbust)"),
        Input("drawing_markers", MARKERS, "drawing markers (from fit of the traces)"),
    )
    params = (
        Param("model", "prim", None, "the UsdGeom.Mesh to warp"),
        Param("camera", "prim", None, "the shot's UsdGeom.Camera"),
        Param("pairs", "prim", None, "scope of the marker pairs (celtex:model selector, celtex:drawing, celtex:weight, "
              "celtex:reverse, celtex:modelRange)"),
        Param("epsilon", "float", 1e-4, "ε of eq. (3): larger is smoother, smaller more precise (§6.1)", range=(1e-12, None)),
        Param("f", "float", 2.5, "exponent of eq. (3): how fast a marker's contribution falls off with distance", range=(0.0, 16.0)),
        Param("distance", "token", "world", "d(t): world-space distance on the reference mesh, or along its surface",
              choices=("world", "surface")),
        Param("samples", "int", 256, "uniform samples per marker for the integrals of eq. (4) (§5.3)", range=(8, 8192)),
        Param("ordinate_adjustment", "bool", True, "adjust the drawing ordinates to the artwork (§6.4)"),
        Param("epsilon_adj", "float", 1e-4, "ε′ of the §6.4 contribution", range=(1e-12, None)),
        Param("f_adj", "float", 2.5, "f′ of the §6.4 contribution", range=(0.0, 16.0)),
        Param("exact", "bool", True, "hit every marker sample: eq. (4)'s misses at the markers interpolated and "
              "added (warp_exact); false is the paper's weighted average alone"),
        Param("exact_radius", "float", 0.25, "ρ of the exact stage: eq. (4) is left as it is farther than this from "
              "every marker (relative to the model's size, like ε)", range=(1e-3, None)),
    )
    outputs = (Output("mesh", MESH_OVER, "an over of the model mesh's points, time-sampled at the frame (schemas/files/warp.md)"),)

    @classmethod
    def validate(cls, stage, prim) -> list[str]:
        pairs = prim.GetRelationship("inputs:pairs").GetTargets()
        return pair_problems(stage, str(pairs[0]), f"{prim.GetPath()}.inputs:pairs") if pairs else []

    def compute(self, ctx) -> None:
        from pxr import Sdf, UsdGeom, Vt

        p = ctx.params
        mesh = shot_mesh(ctx, p["model"])
        camera = shot_camera(ctx, p["camera"])
        model_markers, periodic = read_marker_layer(ctx.inputs["model_markers"][0])
        drawing_markers = {m.label: m for m in read_marker_layer(ctx.inputs["drawing_markers"][0])[0]}
        pairs = frame_markers(ctx.stage(), read_pairs(ctx.stage(), p["pairs"], ctx.frame), p["pairs"], ctx.frame,
                              model_markers=model_markers, drawing_markers=drawing_markers, mesh=mesh, camera=camera,
                              samples=p["samples"], periodic=periodic, report=ctx)
        if not pairs:
            raise BadInput(f"no marker pairs under {p['pairs']}")
        if p["exact"]:
            for a, b, gap, (x, y) in conflicts(pairs, radius=p["exact_radius"], length=_diagonal(mesh.points)):
                ctx.log(f"marker pairs {a!r} and {b!r} share a model point, but their drawing markers are {gap:.1f} "
                        f"px apart there (near {x:.0f}, {y:.0f}); the exact warp meets both halfway")
        try:
            warped = warp_mesh_points(mesh.points, camera, pairs, triangles=mesh.triangles, distance=p["distance"],
                                      epsilon=p["epsilon"], f=p["f"], ordinate_adjustment=p["ordinate_adjustment"],
                                      epsilon_adj=p["epsilon_adj"], f_adj=p["f_adj"], exact=p["exact"],
                                      exact_radius=p["exact_radius"])
        except ValueError as exc:
            raise BadInput(str(exc)) from None
        world = replace(mesh, points=warped).source_points()
        prim = ctx.stage().GetPrimAtPath(p["model"])
        to_local = np.linalg.inv(np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(ctx.frame)))
        local = np.concatenate([world, np.ones((len(world), 1))], axis=1) @ to_local  # row vectors, as USD
        out = new_layer_stage(ctx.output("mesh"))
        over = out.OverridePrim(p["model"])
        attr = over.CreateAttribute("points", Sdf.ValueTypeNames.Point3fArray)
        attr.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(local[:, :3], dtype=np.float32)), ctx.frame)
        save_layer(out)
