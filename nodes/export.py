"""``celtex export``: the warped model over a shot's frames as one animated USD (paper §9.2).

"The warped 3-D model ... could be used for other purposes" (§9.2, 3-D shape control): a
layout artist or an effects TD takes the character's shape as the drawings made it, to
cast a shadow, collide with, or light. The export is one self-contained USD layer that
opens in usdview and passes USD's validators: under ``/Warped``, each warp node's model mesh
with its topology and ``primvars:st`` from the shot and its warped points time-sampled per
frame, in world space (no transform), and the shot camera as ``/Warped/Camera``, its
world transform and lens time-sampled and its aperture conformed to the shot's resolution.
The frames come through the cache as a render has them (computed where missing).

As the paper says, the warped model is made to look right *from the shot camera*: each
vertex moved along its camera ray (its depth kept, §5), so from any other viewpoint the
shape is the crude model's depth under the drawing's outline.
"""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

from celtex.graph.errors import BadInput
from celtex.nodes.markers_view import warp_nodes
from celtex.nodes.node_io import shot_mesh
from celtex.nodes.render import stage_with_warp


ST_PRIMVAR = "st"  # the primvar the warp reads the model's parameterization from


def _prim_name(path: str) -> str:
    """A prim name for a model path: its parts joined (``/Model/Mesh`` -> ``Model_Mesh``)."""
    return "_".join(part for part in path.split("/") if part)


def _copy_st(source, target, st_primvar: str, frame) -> None:
    from pxr import UsdGeom

    st = UsdGeom.PrimvarsAPI(source).GetPrimvar(st_primvar)
    if not st or st.Get(frame) is None:
        raise BadInput(f"{source.GetPath()} has no primvars:{st_primvar}")
    copy = UsdGeom.PrimvarsAPI(target).CreatePrimvar(st_primvar, st.GetTypeName(), st.GetInterpolation())
    copy.Set(st.Get(frame))
    if st.IsIndexed():
        copy.SetIndices(st.GetIndices(frame))


def export_warped(shot, cache, frames: list[int], warps: list[str], out: Path, *, progress=None) -> None:
    """Write the warped models of ``warps`` over ``frames`` and the shot camera to ``out``."""
    from pxr import Gf, Sdf, Usd, UsdGeom

    from celtex.graph.evaluate import pull

    layer_stage = Usd.Stage.CreateInMemory(str(out))
    layer_stage.SetStartTimeCode(frames[0])
    layer_stage.SetEndTimeCode(frames[-1])
    layer_stage.SetTimeCodesPerSecond(shot.stage.GetTimeCodesPerSecond())
    layer_stage.SetFramesPerSecond(shot.stage.GetFramesPerSecond())
    UsdGeom.SetStageUpAxis(layer_stage, UsdGeom.GetStageUpAxis(shot.stage))
    UsdGeom.SetStageMetersPerUnit(layer_stage, UsdGeom.GetStageMetersPerUnit(shot.stage))
    root = UsdGeom.Xform.Define(layer_stage, "/Warped")
    layer_stage.SetDefaultPrim(root.GetPrim())
    width, height = shot.resolution

    cameras = {shot.param_value(shot.nodes[w], shot.nodes[w].type.param("camera"), frames[0]) for w in warps}
    if len(cameras) > 1:
        raise BadInput(f"the warps see through different cameras ({', '.join(sorted(cameras))}): export one with --warp")
    camera = UsdGeom.Camera.Define(layer_stage, "/Warped/Camera")
    transform = camera.AddTransformOp()
    meshes = {}
    for frame in frames:
        entries, _ = pull(shot, frame, cache, warps)
        at_frame = SimpleNamespace(stage=lambda: shot.stage, frame=frame, resolution=shot.resolution)
        for w in warps:
            node = shot.nodes[w]
            params = {p.name: shot.param_value(node, p, frame) for p in node.type.params}
            source = shot.stage.GetPrimAtPath(params["model"])
            warped = shot_mesh(at_frame, params["model"], stage=stage_with_warp(shot.stage, entries[w].files["mesh"]))
            if w not in meshes:
                mesh = meshes[w] = UsdGeom.Mesh.Define(layer_stage, f"/Warped/{_prim_name(params['model'])}")
                source_mesh = UsdGeom.Mesh(source)
                for name in ("faceVertexCounts", "faceVertexIndices", "orientation"):
                    mesh.GetPrim().CreateAttribute(name, source.GetAttribute(name).GetTypeName()).Set(
                        source.GetAttribute(name).Get(frame))
                mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
                mesh.CreateDoubleSidedAttr(True)
                _copy_st(source_mesh.GetPrim(), mesh.GetPrim(), ST_PRIMVAR, frame)
                for flag in ("celtex:periodicU", "celtex:periodicV"):
                    if source.HasAttribute(flag):
                        mesh.GetPrim().CreateAttribute(flag, Sdf.ValueTypeNames.Bool).Set(source.GetAttribute(flag).Get())
            points = warped.source_points()
            meshes[w].GetPointsAttr().Set([Gf.Vec3f(*p) for p in points], frame)
            lo, hi = points.min(axis=0), points.max(axis=0)
            meshes[w].GetExtentAttr().Set([Gf.Vec3f(*lo), Gf.Vec3f(*hi)], frame)
        lens = UsdGeom.Camera(shot.stage.GetPrimAtPath(next(iter(cameras))))
        gf_camera = lens.GetCamera(frame)
        transform.Set(Gf.Matrix4d(gf_camera.transform), frame)
        camera.CreateFocalLengthAttr().Set(gf_camera.focalLength, frame)
        camera.CreateHorizontalApertureAttr().Set(gf_camera.horizontalAperture, frame)
        camera.CreateVerticalApertureAttr().Set(gf_camera.horizontalAperture * height / width, frame)
        near_far = gf_camera.clippingRange
        camera.CreateClippingRangeAttr().Set(Gf.Vec2f(near_far.GetMin(), near_far.GetMax()), frame)
        camera.CreateProjectionAttr().Set(UsdGeom.Tokens.perspective if gf_camera.projection == Gf.Camera.Perspective
                                          else UsdGeom.Tokens.orthographic)
        if progress:
            progress(frame)
    layer_stage.GetRootLayer().customLayerData = {"celtex:exportedFrom": str(shot.path),
                                                  "celtex:frames": f"{frames[0]}-{frames[-1]}"}
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(f".{out.name}.partial{out.suffix}")
    layer_stage.GetRootLayer().Export(str(temporary))
    temporary.replace(out)


def cmd_export(args) -> int:
    from celtex.graph.cache import Cache
    from celtex.graph.frames import FrameSpecError, select_frames
    from celtex.graph.shot import load_shot

    try:
        shot = load_shot(args.shot, cache_dir=args.cache)
        frames = select_frames(args.frames, shot.frames[0], shot.frames[-1])
        warps = warp_nodes(shot, args.warp)
        export_warped(shot, Cache(shot.cache_dir), frames, warps, Path(args.output),
                      progress=lambda f: print(f"celtex export: frame {f}", file=sys.stderr))
    except (BadInput, FrameSpecError) as exc:
        print(f"celtex export: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.output}: {len(warps)} warped model(s) and the camera over frames {frames[0]}-{frames[-1]}")
    return 0
