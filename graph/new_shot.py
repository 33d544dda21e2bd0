"""``celtex new``: start a shot from the standard graph layer, without writing USD by hand.

The new shot folder gets a ``shot.usda`` that sublayers an empty ``markers.usda`` (the
artist's strokes and pairs go there), the user's model and camera layers, and the standard
graph layer that ``celtex.nodes`` registers — the same layer the sample shots sublayer, by
its search path ``@celtex/standard_graph.usda@`` (USD's resolver finds it wherever celtex is
installed, so the shot survives a move of the checkout or the virtual environment). The
shot layer points every node's ``inputs:model``/``inputs:camera`` relationship at the
user's prims and sets the ``inputs:art``, ``inputs:texture`` and ``inputs:plate`` assets, so
the graph itself stays the shared, upgradable layer; each node it overrides also records
the ``node:typeVersion`` the override was written for (see upgrade.py). Nothing here knows
a concrete node: the template is found through the registry and edited by parameter name.

Both layers validate with USD's own validators (``pxr.UsdValidation``): each has a
``defaultPrim``, an ``upAxis`` and a ``metersPerUnit`` (the shot layer the model layer's, the
markers layer USD's fallbacks), and no value names a file USD cannot resolve. So a frame
pattern is never stored as an asset: the drawings become one asset path per frame, time-sampled
(usdview shows the frame's file, packaging and ``UsdUtils.ComputeAllDependencies`` find each
one), and the output paths are strings (files celtex writes are not dependencies).
"""

from __future__ import annotations

import os
from pathlib import Path

from .frames import frame_path, is_frame_numbered, parse_frames
from .provenance import stamp_layer
from .registry import registry
from .shot import ShotError, prepare_usd

#: Terminal outputs of a new shot: (CeltexOutput name, node output name, path).
OUTPUTS = (("Frame", "frame", "render/frame.####.exr"),
           ("Preview", "preview", "render/frame.####.png"),
           ("ContactSheet", "sheet", "render/contact_sheet.png"))


def _first_prim(path: Path, type_name: str, what: str) -> str:
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    for prim in stage.Traverse():
        if prim.GetTypeName() == type_name:
            return str(prim.GetPath())
    raise ShotError(f"{path}: no {type_name} prim found for the {what}")


def new_shot(shot_dir: Path, *, model: Path, camera: Path, art: str, texture: Path, frames: str,
             plate: Path | None = None, resolution: tuple[int, int] | None = None,
             model_prim: str | None = None, camera_prim: str | None = None) -> Path:
    """Write a new shot folder; returns the shot layer's path."""
    from pxr import Gf, Sdf, Usd, UsdGeom

    template = prepare_usd().standard_graph
    if template is None:
        raise ShotError("no standard graph layer is registered (is celtex.nodes installed?)")
    shot_dir = Path(shot_dir).resolve()
    for name in ("shot.usda", "markers.usda"):
        if (shot_dir / name).exists():
            raise ShotError(f"{shot_dir / name} already exists; celtex new never overwrites a shot")
    for path, what in ((model, "model"), (camera, "camera"), (texture, "texture")):
        if not Path(path).is_file():
            raise ShotError(f"the {what} file {path} does not exist")
    frame_list = parse_frames(frames)
    model_prim = model_prim or _first_prim(Path(model), "Mesh", "model")
    camera_prim = camera_prim or _first_prim(Path(camera), "Camera", "camera")
    shot_dir.mkdir(parents=True, exist_ok=True)
    if resolution is None:
        resolution = _image_size(Path(frame_path(os.path.abspath(art), frame_list[0])))

    markers = Usd.Stage.CreateNew(str(shot_dir / "markers.usda"))
    markers.SetInterpolationType(Usd.InterpolationTypeHeld)
    for scope in ("/Markers", "/Markers/Strokes", "/Markers/Pairs"):
        markers.DefinePrim(scope, "Scope")
    stamp_layer(markers.GetRootLayer(), "Markers")
    markers.GetRootLayer().Save()

    rel = lambda p: _anchored(os.path.relpath(Path(p).resolve(), shot_dir))  # noqa: E731
    layer = Sdf.Layer.CreateNew(str(shot_dir / "shot.usda"))
    layer.subLayerPaths = ["./markers.usda", rel(model), rel(camera), template]
    layer.startTimeCode, layer.endTimeCode = frame_list[0], frame_list[-1]
    model_stage = Usd.Stage.Open(str(model))
    stamp_layer(layer, "Shot", up_axis=UsdGeom.GetStageUpAxis(model_stage),
                meters_per_unit=UsdGeom.GetStageMetersPerUnit(model_stage))
    stage = Usd.Stage.Open(layer)
    shot = stage.DefinePrim("/Shot", "CeltexShot")
    shot.CreateAttribute("resolution", Sdf.ValueTypeNames.Int2, variability=Sdf.VariabilityUniform).Set(Gf.Vec2i(*resolution))
    art = _anchored(os.path.relpath(os.path.abspath(art), shot_dir))
    assets = {"art": art, "texture": rel(texture), "plate": rel(plate) if plate else None}
    sources = {}
    for prim in (p for p in stage.Traverse() if p.HasAttribute("node:type")):
        for name, target in (("model", model_prim), ("camera", camera_prim)):
            if prim.HasRelationship(f"inputs:{name}"):
                prim.GetRelationship(f"inputs:{name}").SetTargets([target])
        node_type = registry().get(prim.GetAttribute("node:type").Get())
        for param in node_type.params if node_type else ():
            value = assets.get(param.name) if param.type == "asset" else None
            if value:
                attr = prim.CreateAttribute(f"inputs:{param.name}", Sdf.ValueTypeNames.Asset)
                # frame-numbered: one asset path per frame (USD resolves each; it cannot resolve ####)
                for frame in frame_list if is_frame_numbered(value) else ():
                    attr.Set(Sdf.AssetPath(frame_path(value, frame)), frame)
                if not is_frame_numbered(value):
                    attr.Set(value)
        for output in node_type.outputs if node_type else ():
            sources.setdefault(output.name, prim.GetPath().AppendProperty(f"outputs:{output.name}"))
        if node_type and layer.GetPrimAtPath(prim.GetPath()):  # an override written for this version
            prim.GetAttribute("node:typeVersion").Set(node_type.version)
    for name, output, path in OUTPUTS:
        if output not in sources:
            continue
        out = stage.DefinePrim(f"/Shot/{name}", "CeltexOutput")
        out.CreateAttribute("path", Sdf.ValueTypeNames.String, variability=Sdf.VariabilityUniform).Set(path)
        out.CreateRelationship("source").SetTargets([sources[output]])
    layer.Save()
    return shot_dir / "shot.usda"


def _anchored(relative: str) -> str:
    """``./x`` for ``x``: an asset path anchored to its layer. A bare ``x`` is a search path
    to USD's resolver, which packaging (``UsdUtils.CreateNewUsdzPackage``) remaps and then
    fails to resolve."""
    return relative if relative.startswith(("./", "../")) else "./" + relative


def _image_size(first: Path) -> tuple[int, int]:
    import OpenImageIO as oiio

    spec = oiio.ImageInput.open(str(first)) if first.is_file() else None
    if spec is None:
        raise ShotError(f"cannot read the first drawing {first} to find the resolution; pass --resolution WxH")
    try:
        return spec.spec().full_width, spec.spec().full_height
    finally:
        spec.close()


def copy_shot(shot: Path, dest_dir: Path) -> Path:
    """Copy a shot's folder (without its cache and renders) to ``dest_dir``; sublayers that
    point outside the folder by a relative path are re-anchored as absolute paths, so the
    copy composes the same (search paths such as ``celtex/standard_graph.usda`` stay as they
    are). Returns the copy's shot layer. For trying edits on a shot without touching it."""
    import shutil

    from pxr import Sdf

    shot = Path(shot).resolve()
    shutil.copytree(shot.parent, dest_dir, ignore=shutil.ignore_patterns(".celtex", "render", "__pycache__"))
    copy = Path(dest_dir) / shot.name
    layer = Sdf.Layer.FindOrOpen(str(copy))
    paths = []
    for sub in layer.subLayerPaths:
        source = (shot.parent / sub).resolve()
        anchored = sub.startswith(("./", "../"))
        paths.append(str(source) if anchored and not source.is_relative_to(shot.parent) else sub)
    layer.subLayerPaths = paths
    layer.Save()
    return copy
