"""File adapters shared by the node classes: multi-pass EXRs, USD layers, camera and mesh.

The node classes stay thin: each reads its files here, calls its module's algorithm on
arrays, and writes its outputs here. Reading errors become :class:`BadInput` naming the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from celtex.graph.errors import BadInput
from celtex.graph.provenance import stamp_layer
from celtex.nodes.camera import Camera, camera_from_usd
from celtex.nodes.imageio import ImageReadError, read_image, write_exr
from celtex.nodes.mesh import MeshError, TriMesh, mesh_from_usd


def read_passes(path: Path, names: tuple[str, ...]) -> tuple[dict[str, np.ndarray], dict]:
    """Named passes of a multi-channel EXR: ``P`` gathers ``P.x/P.y/P.z``; plus its attributes."""
    try:
        image = read_image(path)
    except ImageReadError as exc:
        raise BadInput(str(exc), file=str(path)) from None
    passes = {}
    for name in names:
        if name in image.channels:
            passes[name] = image.channel(name)
        elif f"{name}.x" in image.channels:
            passes[name] = np.stack([image.channel(f"{name}.{c}") for c in "xyz"], axis=-1)
        else:
            raise BadInput(f"no pass {name!r} (channels: {', '.join(image.channels)})", file=str(path))
    return passes, dict(image.attributes)


def write_passes(path: Path, passes: dict[str, np.ndarray], attributes: dict | None = None) -> None:
    """Write (H, W) and (H, W, 3) passes as one float32 EXR; 3-channel passes as ``name.x/y/z``."""
    channels, planes = [], []
    for name, arr in passes.items():
        if arr.ndim == 3:
            channels += [f"{name}.{c}" for c in "xyz"]
            planes += [arr[..., i] for i in range(3)]
        else:
            channels.append(name)
            planes.append(arr)
    write_exr(path, np.stack(planes, axis=-1).astype(np.float32), channels, attributes=attributes)


def new_layer_stage(path: Path):
    """A stage whose root layer will be saved at ``path`` (a .usda cache temp file) by
    :func:`save_layer`."""
    from pxr import Usd

    return Usd.Stage.CreateNew(str(path))


def save_layer(stage) -> None:
    """Save a node's output layer with celtex's metadata: its one root prim as the default
    prim, ``upAxis``, ``metersPerUnit``, and the format and node in ``customLayerData``
    (:func:`celtex.graph.provenance.stamp_layer`). Every USD layer a node writes is saved here."""
    layer = stage.GetRootLayer()
    roots = [prim.name for prim in layer.rootPrims]
    if len(roots) != 1:
        raise ValueError(f"a node's output layer has one root prim; {layer.identifier} has {roots}")
    stamp_layer(layer, roots[0])
    layer.Save()


def open_layer_stage(path: Path):
    from pxr import Tf, Usd

    try:
        return Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        raise BadInput(f"cannot open USD layer: {exc}", file=str(path)) from None


def shot_camera(ctx, prim_path: str, *, frame: float | None = None) -> Camera:
    """The shot camera at the frame (or at ``frame``, one a ``frame_offset`` input is read at),
    fitted to the shot's resolution."""
    prim = ctx.stage().GetPrimAtPath(prim_path)
    if not prim or prim.GetTypeName() != "Camera":
        raise BadInput(f"{prim_path} is not a UsdGeom.Camera")
    width, height = ctx.resolution
    return camera_from_usd(prim, ctx.frame if frame is None else frame, width, height)


def shot_mesh(ctx, prim_path: str, *, stage=None, st_primvar: str = "st", frame: float | None = None) -> TriMesh:
    """The model mesh at the frame (or at ``frame``), from the shot stage (or ``stage``, e.g.
    with a warp over)."""
    stage = stage or ctx.stage()
    prim = stage.GetPrimAtPath(prim_path)
    if not prim:
        raise BadInput(f"model prim {prim_path} does not exist")
    try:
        return mesh_from_usd(prim, ctx.frame if frame is None else frame, st_primvar=st_primvar)
    except MeshError as exc:
        raise BadInput(str(exc), file=prim.GetPrimStack()[0].layer.realPath if prim.GetPrimStack() else None) from None


#: The model's periodic parameter directions (uv-image attributes; also on a curves layer's
#: root prim, celtex.nodes.markers_layer).
PERIODIC_U, PERIODIC_V = "celtex:periodicU", "celtex:periodicV"
#: The border kinds the model really has (uv-image attribute, comma-separated labels).
BORDERS = "celtex:borders"
