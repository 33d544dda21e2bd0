"""``celtex new``: start a shot from the standard graph layer, without writing USD by hand.

The new shot folder gets a ``shot.usda`` that sublayers an empty ``markers.usda`` (the
artist's strokes and pairs go there), the user's model and camera layers, and the standard
graph layer that ``celtex.nodes`` registers — the same layer the sample shots sublayer. The
shot layer points every node's ``inputs:model``/``inputs:camera`` relationship at the
user's prims and sets the ``inputs:art``, ``inputs:texture`` and ``inputs:plate`` assets, so
the graph itself stays the shared, upgradable layer. Nothing here knows a concrete node:
the template is found through the registry and edited by parameter name.
"""

from __future__ import annotations

import os
from pathlib import Path

from .frames import frame_path, parse_frames
from .registry import registry
from .shot import ShotError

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
    from pxr import Gf, Sdf, Usd

    template = registry().standard_graph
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
    markers.GetRootLayer().Save()

    rel = lambda p: os.path.relpath(Path(p).resolve(), shot_dir)  # noqa: E731
    layer = Sdf.Layer.CreateNew(str(shot_dir / "shot.usda"))
    layer.subLayerPaths = ["./markers.usda", rel(model), rel(camera), str(template)]
    layer.startTimeCode, layer.endTimeCode = frame_list[0], frame_list[-1]
    stage = Usd.Stage.Open(layer)
    shot = stage.DefinePrim("/Shot", "CeltexShot")
    shot.CreateAttribute("resolution", Sdf.ValueTypeNames.Int2, variability=Sdf.VariabilityUniform).Set(Gf.Vec2i(*resolution))
    art = os.path.relpath(os.path.abspath(art), shot_dir)
    assets = {"art": art, "texture": rel(texture), "plate": rel(plate) if plate else None}
    sources = {}
    for prim in (p for p in stage.Traverse() if p.HasAttribute("node:type")):
        for name, target in (("model", model_prim), ("camera", camera_prim)):
            if prim.HasRelationship(f"inputs:{name}"):
                prim.GetRelationship(f"inputs:{name}").SetTargets([target])
        node_type = registry().get(prim.GetAttribute("node:type").Get())
        for param in node_type.params if node_type else ():
            if param.type == "asset" and assets.get(param.name):
                prim.CreateAttribute(f"inputs:{param.name}", Sdf.ValueTypeNames.Asset).Set(assets[param.name])
        for output in node_type.outputs if node_type else ():
            sources.setdefault(output.name, prim.GetPath().AppendProperty(f"outputs:{output.name}"))
    for name, output, path in OUTPUTS:
        if output not in sources:
            continue
        out = stage.DefinePrim(f"/Shot/{name}", "CeltexOutput")
        out.CreateAttribute("path", Sdf.ValueTypeNames.Asset, variability=Sdf.VariabilityUniform).Set(path)
        out.CreateRelationship("source").SetTargets([sources[output]])
    layer.Save()
    return shot_dir / "shot.usda"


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
    point outside the folder are re-anchored as absolute paths, so the copy composes the
    same. Returns the copy's shot layer. For trying edits on a shot without touching it."""
    import shutil

    from pxr import Sdf

    shot = Path(shot).resolve()
    shutil.copytree(shot.parent, dest_dir, ignore=shutil.ignore_patterns(".celtex", "render", "__pycache__"))
    copy = Path(dest_dir) / shot.name
    layer = Sdf.Layer.FindOrOpen(str(copy))
    paths = []
    for sub in layer.subLayerPaths:
        source = (shot.parent / sub).resolve()
        paths.append(sub if os.path.isabs(sub) or source.is_relative_to(shot.parent) else str(source))
    layer.subLayerPaths = paths
    layer.Save()
    return copy
