"""Cache keys: what a node reads at a frame, hashed (DESIGN.md, "The engine contract").

A node's key for a frame is the SHA-256 of its type and version, celtex's file format version
(every output file carries it: provenance.py), its parameters resolved at
that frame, the keys of its upstream outputs, the content digests of the external files it
reads, the USD prims it reads (their paths, and their attribute values at the frame: a
node may write the path, as the warp's over does), and the identity of what it declares it
reads from outside the shot (``environment``: the OCIO config, for the nodes that convert
colour). A node with inputs read at other frames (``Input.frame_offset``: motion vectors)
holds its upstream keys at those frames, and its prims' digests at each of them too (None
where the frame is outside the shot), since it may read its camera there. Not its own name
or prim path, so identical nodes share an entry, and not the frame, unless the type is
frame-varying: a node whose inputs do not vary in time has one key for the shot. A per-shot node's key is over the
frames it takes and their upstream keys, its parameters resolved once for the shot.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from .provenance import FORMAT


def canonical_json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def hash_ingredients(ingredients: dict) -> str:
    return hashlib.sha256(canonical_json(ingredients).encode()).hexdigest()[:32]


def prim_digest(prim, frame: float) -> str:
    """Digest of everything a node can read from ``prim`` at ``frame``: its world transform,
    and the type and attribute values of every prim in its subtree at that time code."""
    from pxr import Usd, UsdGeom

    time = Usd.TimeCode(frame)
    h = hashlib.sha256()
    if prim.IsA(UsdGeom.Xformable):
        h.update(np.asarray(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time)).tobytes())
    root = prim.GetPath()
    for p in Usd.PrimRange(prim):
        h.update(f"\0{p.GetPath().MakeRelativePath(root)}:{p.GetTypeName()}".encode())
        for attr in sorted(p.GetAttributes(), key=lambda a: a.GetName()):
            if not attr.HasValue():
                continue
            h.update(f"\0{attr.GetName()}=".encode())
            h.update(_value_bytes(attr.Get(time)))
        for rel in sorted(p.GetRelationships(), key=lambda r: r.GetName()):
            h.update(f"\0{rel.GetName()}->{','.join(map(str, rel.GetTargets()))}".encode())
    return h.hexdigest()


def _value_bytes(value: Any) -> bytes:
    if value is None or isinstance(value, (bool, int, float, str)):
        return repr(value).encode()
    try:
        arr = np.asarray(value)
        if arr.dtype != object:
            return str(arr.dtype).encode() + str(arr.shape).encode() + arr.tobytes()
    except (TypeError, ValueError):
        pass
    return repr(value).encode()


def node_ingredients(shot, node, frame: float | None, upstream: dict[str, list[str]], digest_file, *,
                     frames: list[int] | None = None) -> tuple[dict, dict]:
    """(ingredients that are hashed, the resolved parameters that compute will see).

    ``upstream`` maps each input to its ``"<key>:<output>"`` strings, in connection order
    (for a per-shot node, ``frame`` None, ``"<frame>:<key>:<output>"`` over its ``frames``;
    for an input read at another frame, the keys at that frame, none outside the shot);
    ``digest_file(path) -> sha256`` digests external files (memoized by the cache).
    """
    params: dict[str, Any] = {}
    hashed: dict[str, Any] = {}
    offsets = sorted({i.frame_offset for i in node.type.inputs if i.frame_offset}) if frame is not None else []
    for p in node.type.params:
        value = shot.param_value(node, p, frame)
        params[p.name] = value
        if p.type == "asset":
            hashed[p.name] = {"file": digest_file(Path(value))} if value else None
        elif p.type == "prim":
            prim = shot.stage.GetPrimAtPath(value) if value else None
            hashed[p.name] = {"prim": prim_digest(prim, frame), "path": value} if prim else None
            if prim and offsets:  # read at the neighbour frames too (declare.Input.frame_offset)
                at = {o: shot.neighbour(frame, o) for o in offsets}
                hashed[p.name]["at"] = {f"{o:+d}": None if f is None else prim_digest(prim, f) for o, f in at.items()}
        else:
            hashed[p.name] = value
    ingredients = {"type": node.type.name, "version": node.type.version, "format": FORMAT, "params": hashed,
                   "inputs": upstream, "frame": frame if node.type.frame_varying else None}
    if node.type.environment:  # what it reads from outside the shot (declare.Environment)
        ingredients["environment"] = {e.name: e.identity() for e in node.type.environment}
    if frames is not None:
        ingredients["frames"] = frames
    return ingredients, params
