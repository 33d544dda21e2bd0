"""The markers layer: every reader, writer and authoring call for celtex's curve files.

One module owns the USD form of everything drawn or found along a curve, so the nodes, the
sample shots' ``make_shot.py``, the ``celtex markers`` commands and the editor read and write
them alike and can never disagree (DESIGN.md; layouts in schemas/files/markers.md and
schemas/files/warp.md):

* **strokes** — the artist's rough strokes in the shot's ``markers.usda`` (§4.4): linear
  ``BasisCurves`` under the strokes scope, points time-sampled per frame
  (:func:`define_stroke`, :func:`set_stroke_points`, :func:`read_strokes`);
* **pairs** — a model marker selector, a drawing stroke and a weight (§5.2, §6.3), prims
  under the pairs scope (:func:`define_pair`, :func:`read_pairs`, :func:`read_curve_points`),
  and the selectors that name a frame's model markers (:func:`model_selectors`,
  :func:`select_model_marker`);
* **auto marks** — what ``celtex markers auto`` made says so (``celtex:origin = "auto"``,
  with its per-frame confidence; :func:`mark_auto`, :func:`origin_of`), pairs are switched
  per frame (:func:`set_pair_active`, :func:`set_pair_model`), and the markers layer is saved
  atomically beside a backup (:func:`open_markers_file`, :func:`save_markers_file`);
* **keys and carried frames** — per stroke and frame, what a tool wrote there and from which
  key frame ``celtex markers carry`` carried it (:func:`mark_written`), so that points a person
  drew or edited are told from a tool's (:func:`frame_origin`, :func:`make_key`);
* **traces** — the trace stage's strokes snapped onto the ink, one linear ``BasisCurves``
  per stroke under ``/Traces`` (:func:`new_trace_layer`, :func:`write_trace`,
  :func:`read_traces`, :func:`read_unsnapped_segments`);
* **chains** — the silhouette stage's pixel chains (§4.1) under ``/Chains``
  (:func:`write_chain_layer`, :func:`read_chain_layer`; :func:`write_chains`,
  :func:`read_chains` on a stage);
* **model and drawing markers** — fitted curves (§4.2, §4.3) under ``/Markers``
  (:func:`write_marker_layer`, :func:`read_marker_layer`; :func:`write_markers`,
  :func:`read_markers` on a stage).

The data types (:class:`~celtex.nodes.curves.Chain`, :class:`~celtex.nodes.curves.MarkerCurve`)
and their maths live in ``celtex.nodes.curves``; this module only moves them in and out of USD.
"""

from __future__ import annotations

import os
import re
import shutil

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from celtex.graph.errors import BadInput
from celtex.nodes import bspline
from celtex.nodes.curves import BORDER_LABELS, MODEL_LABELS, SILHOUETTE, Chain, MarkerCurve
from celtex.nodes.node_io import PERIODIC_U, PERIODIC_V, new_layer_stage, open_layer_stage, save_layer

LABEL_ATTR = "celtex:label"
TEXTURE_ID_ATTR = "celtex:textureId"

#: Root prims of the curve layers the nodes write (schemas/files/markers.md).
CHAINS_ROOT = "/Chains"
MARKERS_ROOT = "/Markers"
TRACES_ROOT = "/Traces"
#: On a traced stroke: the indices of the stroke's segments that found no ink (kept as drawn).
UNSNAPPED_ATTR = "celtex:unsnappedSegments"


# ------------------------------------------------------------------- chains and markers

def _xy_to_points(xy: np.ndarray):
    from pxr import Vt

    pts = np.zeros((len(xy), 3), dtype=np.float32)
    pts[:, :2] = xy
    return Vt.Vec3fArray.FromNumpy(pts)


def _set_primvar(curves, name: str, type_name, values: np.ndarray, interpolation: str) -> None:
    from pxr import UsdGeom

    primvar = UsdGeom.PrimvarsAPI(curves).CreatePrimvar(name, type_name, interpolation)
    primvar.Set(type_name.type.pythonClass.FromNumpy(np.ascontiguousarray(values, dtype=np.float32)))


def _get_primvar(prim, name: str, width: int, time) -> np.ndarray | None:
    from pxr import UsdGeom

    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not primvar or not primvar.HasValue():
        return None
    value = primvar.Get(time)
    return np.asarray(value, dtype=np.float64).reshape(-1, width)


def _set_extent(curves) -> None:
    from pxr import Usd, UsdGeom

    extent = UsdGeom.Boundable.ComputeExtentFromPlugins(curves, Usd.TimeCode.Default())
    if extent is not None:
        curves.CreateExtentAttr(extent)


def _set_identity(prim, label: str, texture_id: int) -> None:
    from pxr import Sdf

    prim.CreateAttribute(LABEL_ATTR, Sdf.ValueTypeNames.Token, custom=True).Set(label)
    prim.CreateAttribute(TEXTURE_ID_ATTR, Sdf.ValueTypeNames.Int, custom=True).Set(int(texture_id))


def _get_identity(prim) -> tuple[str, int]:
    label_attr = prim.GetAttribute(LABEL_ATTR)
    if not label_attr or label_attr.Get() is None:
        raise ValueError(f"{prim.GetPath()}: no {LABEL_ATTR} attribute; not a celtex marker prim")
    tid = prim.GetAttribute(TEXTURE_ID_ATTR)
    return str(label_attr.Get()), int(tid.Get()) if tid and tid.Get() is not None else 0


def _children(stage, parent_path: str, type_name: str):
    parent = stage.GetPrimAtPath(parent_path)
    if not parent:
        raise ValueError(f"no prim at {parent_path}")
    return [c for c in parent.GetChildren() if c.GetTypeName() == type_name]


def write_chains(stage, parent_path: str, chains: list[Chain]) -> list[str]:
    """Write chains as linear ``BasisCurves`` prims ``<parent>/chain_0000 ...``; returns their paths."""
    from pxr import Sdf, UsdGeom, Vt

    UsdGeom.Scope.Define(stage, parent_path)
    paths = []
    for i, chain in enumerate(chains):
        path = f"{parent_path}/chain_{i:04d}"
        curves = UsdGeom.BasisCurves.Define(stage, path)
        curves.CreateTypeAttr(UsdGeom.Tokens.linear)
        curves.CreateWrapAttr(UsdGeom.Tokens.periodic if chain.closed else UsdGeom.Tokens.nonperiodic)
        curves.CreateCurveVertexCountsAttr(Vt.IntArray([len(chain.xy)]))
        curves.CreatePointsAttr(_xy_to_points(chain.xy))
        _set_primvar(curves, "st", Sdf.ValueTypeNames.TexCoord2fArray, chain.st, UsdGeom.Tokens.vertex)
        _set_primvar(curves, "P", Sdf.ValueTypeNames.Point3fArray, chain.P, UsdGeom.Tokens.vertex)
        _set_extent(curves)
        _set_identity(curves.GetPrim(), chain.label, chain.texture_id)
        paths.append(path)
    return paths


def read_chains(stage, parent_path: str, *, time=None) -> list[Chain]:
    """Read back the chains written by :func:`write_chains` (children of ``parent_path``, in order)."""
    from pxr import Usd, UsdGeom

    time = Usd.TimeCode.Default() if time is None else time
    chains = []
    for prim in _children(stage, parent_path, "BasisCurves"):
        curves = UsdGeom.BasisCurves(prim)
        if curves.GetTypeAttr().Get() != UsdGeom.Tokens.linear:
            raise ValueError(f"{prim.GetPath()}: a chain must be a linear BasisCurves")
        label, texture_id = _get_identity(prim)
        xy = np.asarray(curves.GetPointsAttr().Get(time), dtype=np.float64)[:, :2]
        st, P = _get_primvar(prim, "st", 2, time), _get_primvar(prim, "P", 3, time)
        if st is None or P is None:
            raise ValueError(f"{prim.GetPath()}: a chain needs primvars st and P")
        closed = curves.GetWrapAttr().Get() == UsdGeom.Tokens.periodic
        chains.append(Chain(label=label, closed=closed, xy=xy, st=st, P=P, texture_id=texture_id))
    return chains


def write_markers(stage, parent_path: str, markers: list[MarkerCurve]) -> list[str]:
    """Write markers as order-4 ``NurbsCurves`` prims ``<parent>/marker_0000 ...``; returns their paths.

    Open: ``K`` points, clamped uniform knots. Closed: ``K + 3`` points (the first three
    repeated) on periodic uniform knots. ``st`` and ``P`` are vertex (per control point)
    primvars; a closed ``st`` repeats its first three values plus ``st_wrap``.
    """
    from pxr import Gf, Sdf, UsdGeom, Vt

    UsdGeom.Scope.Define(stage, parent_path)
    paths = []
    for i, marker in enumerate(markers):
        path = f"{parent_path}/marker_{i:04d}"
        curves = UsdGeom.NurbsCurves.Define(stage, path)
        xy = bspline.extend_periodic(marker.xy) if marker.closed else marker.xy
        curves.CreatePointsAttr(_xy_to_points(xy))
        curves.CreateCurveVertexCountsAttr(Vt.IntArray([len(xy)]))
        curves.CreateOrderAttr(Vt.IntArray([bspline.ORDER]))
        curves.CreateKnotsAttr(Vt.DoubleArray(bspline.knots(marker.n_control, closed=marker.closed).tolist()))
        curves.CreateRangesAttr(Vt.Vec2dArray([Gf.Vec2d(0.0, 1.0)]))
        if marker.st is not None:
            st = bspline.extend_periodic(marker.st, shift=marker.st_wrap) if marker.closed else marker.st
            _set_primvar(curves, "st", Sdf.ValueTypeNames.TexCoord2fArray, st, UsdGeom.Tokens.vertex)
        if marker.P is not None:
            P = bspline.extend_periodic(marker.P) if marker.closed else marker.P
            _set_primvar(curves, "P", Sdf.ValueTypeNames.Point3fArray, P, UsdGeom.Tokens.vertex)
        _set_extent(curves)
        _set_identity(curves.GetPrim(), marker.label, marker.texture_id)
        paths.append(path)
    return paths


def read_markers(stage, parent_path: str, *, time=None) -> list[MarkerCurve]:
    """Read back the markers written by :func:`write_markers`, checking they are celtex's splines."""
    from pxr import Usd, UsdGeom

    time = Usd.TimeCode.Default() if time is None else time
    markers = []
    for prim in _children(stage, parent_path, "NurbsCurves"):
        curves = UsdGeom.NurbsCurves(prim)
        where = str(prim.GetPath())
        order = list(curves.GetOrderAttr().Get(time) or [])
        if order != [bspline.ORDER]:
            raise ValueError(f"{where}: a marker is one order-4 (cubic) curve, got order {order}")
        pts = np.asarray(curves.GetPointsAttr().Get(time), dtype=np.float64)[:, :2]
        kv = np.asarray(curves.GetKnotsAttr().Get(time), dtype=np.float64)
        closed = len(kv) == len(pts) + 4 and kv[0] < kv[1]
        n_ctrl = len(pts) - 3 if closed else len(pts)
        if n_ctrl < bspline.min_control_points(closed=closed) or len(kv) != len(pts) + 4:
            raise ValueError(f"{where}: {len(pts)} points and {len(kv)} knots do not make a cubic B-spline")
        if not np.allclose(kv, bspline.knots(n_ctrl, closed=closed), rtol=0, atol=1e-12):
            raise ValueError(f"{where}: knots are not the uniform {'periodic' if closed else 'clamped'} knots of a celtex marker")
        st, P = _get_primvar(prim, "st", 2, time), _get_primvar(prim, "P", 3, time)
        st_wrap = np.zeros(2)
        if closed:
            if not np.array_equal(pts[n_ctrl:], pts[:3]):
                raise ValueError(f"{where}: a periodic curve must repeat its first three points at the end")
            if st is not None:
                st_wrap = np.round(st[n_ctrl] - st[0])
                st = st[:n_ctrl]
            if P is not None:
                P = P[:n_ctrl]
            pts = pts[:n_ctrl]
        label, texture_id = _get_identity(prim)
        markers.append(MarkerCurve(label=label, closed=closed, xy=pts, st=st, P=P,
                                   texture_id=texture_id, st_wrap=st_wrap))
    return markers


def write_periodic(prim, periodic: tuple[bool, bool]) -> None:
    """Record the model's periodic parameter directions on a curves layer's root prim."""
    from pxr import Sdf

    for name, flag in zip((PERIODIC_U, PERIODIC_V), periodic):
        prim.CreateAttribute(name, Sdf.ValueTypeNames.Bool).Set(bool(flag))


def read_periodic(prim) -> tuple[bool, bool]:
    return tuple(bool(prim.GetAttribute(n).Get()) if prim and prim.HasAttribute(n) else False
                 for n in (PERIODIC_U, PERIODIC_V))


def write_chain_layer(path: Path, chains: list[Chain], periodic: tuple[bool, bool]) -> None:
    """Write chains and the model's periodic directions as a chains layer at ``path``."""
    stage = new_layer_stage(path)
    write_chains(stage, CHAINS_ROOT, chains)
    root = stage.GetPrimAtPath(CHAINS_ROOT) or stage.DefinePrim(CHAINS_ROOT, "Scope")
    write_periodic(root, periodic)
    save_layer(stage)


def read_chain_layer(path: Path) -> tuple[list[Chain], tuple[bool, bool]]:
    """A chains layer (silhouette's output): its chains and the model's periodic directions.
    Errors name the file."""
    stage = open_layer_stage(path)
    try:
        return read_chains(stage, CHAINS_ROOT), read_periodic(stage.GetPrimAtPath(CHAINS_ROOT))
    except ValueError as exc:
        raise BadInput(f"not a celtex chains layer: {exc}", file=str(path)) from None


def read_marker_layer(path: Path) -> tuple[list[MarkerCurve], tuple[bool, bool]]:
    """A markers layer (fit's, ghostbust's output): its marker curves and the model's
    periodic directions. Errors name the file."""
    stage = open_layer_stage(path)
    try:
        return read_markers(stage, MARKERS_ROOT), read_periodic(stage.GetPrimAtPath(MARKERS_ROOT))
    except ValueError as exc:
        raise BadInput(f"not a celtex markers layer: {exc}", file=str(path)) from None


def write_marker_layer(path: Path, markers, periodic: tuple[bool, bool]) -> None:
    """Write marker curves and the model's periodic directions as a markers layer at ``path``."""
    stage = new_layer_stage(path)
    write_markers(stage, MARKERS_ROOT, markers)
    write_periodic(stage.GetPrimAtPath(MARKERS_ROOT), periodic)
    save_layer(stage)


# ------------------------------------------------------------------------------ strokes

def define_stroke(stage, path: str, *, closed: bool):
    """Author an artist's stroke in a markers layer: a linear ``BasisCurves`` (the form
    :func:`read_strokes` reads), closed when ``wrap = "periodic"``. Set its points per frame
    with :func:`set_stroke_points`."""
    from pxr import UsdGeom

    stroke = UsdGeom.BasisCurves.Define(stage, path)
    stroke.CreateTypeAttr("linear")
    stroke.CreateWrapAttr("periodic" if closed else "nonperiodic")
    return stroke


def set_stroke_points(stroke, frame: float, xy) -> None:
    """The stroke's image-space points (M, 2) on ``frame`` (a time sample; none: no stroke there)."""
    from pxr import Gf

    stroke.GetPointsAttr().Set([Gf.Vec3f(float(x), float(y), 0.0) for x, y in xy], frame)
    stroke.GetCurveVertexCountsAttr().Set([len(xy)] if len(xy) else [], frame)


def read_strokes(stage, strokes_path: str, frame: float) -> dict[str, tuple[np.ndarray, bool]]:
    """The artist's strokes at a frame: {name: ((M, 2) image-space points, closed)}.

    Strokes are linear ``UsdGeom.BasisCurves`` children of ``strokes_path`` in the markers
    layer, their ``points`` time-sampled per frame (x, y in pixels; z ignored); ``wrap =
    "periodic"`` marks a closed stroke. A stroke with no points at the frame is absent there.
    """
    from pxr import Usd, UsdGeom

    root = stage.GetPrimAtPath(strokes_path)
    if not root:
        raise BadInput(f"strokes prim {strokes_path} does not exist")
    strokes = {}
    for prim in root.GetChildren():
        if not prim.IsA(UsdGeom.BasisCurves):
            continue
        curves = UsdGeom.BasisCurves(prim)
        points = curves.GetPointsAttr().Get(Usd.TimeCode(frame))
        if points is None or len(points) == 0:
            continue
        xy = np.asarray(points, dtype=np.float64)[:, :2]
        if not np.all(np.isfinite(xy)):
            raise BadInput(f"stroke {prim.GetPath()} has NaN or infinite points")
        strokes[prim.GetName()] = (xy, curves.GetWrapAttr().Get() == "periodic")
    return strokes


# ------------------------------------------------------------------------------- traces

#: A stroke's choice of line where the artist drew it twice: nearest (default), outer, inner.
PREFER_ATTR = "celtex:prefer"


def new_trace_layer(path: Path):
    """A stage for the trace stage's output at ``path``, its ``/Traces`` scope defined; add
    each stroke with :func:`write_trace`, then save its root layer."""
    from pxr import UsdGeom

    stage = new_layer_stage(path)
    UsdGeom.Scope.Define(stage, TRACES_ROOT)
    return stage


def write_trace(stage, name: str, chain: np.ndarray, *, closed: bool, unsnapped: Sequence[int]) -> None:
    """One traced stroke: its pixel chain (N, 2), closed or not, and the indices of the
    stroke's segments that found no ink (kept as drawn)."""
    from pxr import Gf, Sdf, UsdGeom, Vt

    curve = UsdGeom.BasisCurves.Define(stage, f"{TRACES_ROOT}/{name}")
    curve.CreateTypeAttr("linear")
    curve.CreateWrapAttr("periodic" if closed else "nonperiodic")
    curve.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(float(x), float(y), 0.0) for x, y in chain]))
    curve.CreateCurveVertexCountsAttr(Vt.IntArray([len(chain)]))
    curve.GetPrim().CreateAttribute(UNSNAPPED_ATTR, Sdf.ValueTypeNames.IntArray).Set(Vt.IntArray(list(unsnapped)))


def read_traces(stage) -> dict[str, tuple[np.ndarray, bool]]:
    """The traced chains of a trace layer (:func:`write_trace`): {stroke name: ((N, 2) points, closed)}."""
    from pxr import UsdGeom

    traces = {}
    for prim in stage.GetPrimAtPath(TRACES_ROOT).GetChildren():
        curves = UsdGeom.BasisCurves(prim)
        traces[prim.GetName()] = (np.asarray(curves.GetPointsAttr().Get(), dtype=np.float64)[:, :2],
                                  curves.GetWrapAttr().Get() == "periodic")
    return traces


def read_unsnapped_segments(stage) -> dict[str, tuple[int, ...]]:
    """Per traced stroke, the indices of its segments that found no ink (:func:`write_trace`)."""
    out = {}
    for prim in stage.GetPrimAtPath(TRACES_ROOT).GetChildren():
        attr = prim.GetAttribute(UNSNAPPED_ATTR)
        out[prim.GetName()] = tuple(int(i) for i in (attr.Get() or [])) if attr else ()
    return out


# -------------------------------------------------------------------------------- pairs

#: A pair's ``celtex:model`` that starts so names a curve drawn on the model in parameter
#: space (§6.3 extra markers and marker points) instead of a detected marker.
ST_PREFIX = "st:"


@dataclass(frozen=True)
class PairSpec:
    """A marker pair authored in the markers layer (a prim under the pairs scope)."""

    name: str
    model: str      # selector: "silhouette:0", "border:u0", "border:u0:1" ..., or "st:<curve prim>"
    drawing: str    # name of the drawing marker (the stroke prim's name)
    weight: float
    path: str = ""          # the pair prim
    drawing_path: str = ""  # the stroke prim its celtex:drawing targets
    reverse: bool | None = None                     # celtex:reverse: the stroke runs against the model marker
    model_range: tuple[float, float] | None = None  # celtex:modelRange: the stretch of the model marker covered


#: On a pair: the stroke runs against (true) or along (false) its model marker's order, in
#: place of the direction its ends give (open pairs) or the best fit gives (closed ones).
REVERSE_ATTR = "celtex:reverse"
#: On a pair: (lo, hi), 0 <= lo < hi <= 1, the stretch of the model marker an open stroke
#: covers, as fractions of the marker's image arc length, in place of the stretch its ends give.
MODEL_RANGE_ATTR = "celtex:modelRange"


def _model_range_problem(value) -> str | None:
    """What is wrong with a ``celtex:modelRange`` value, or None."""
    lo, hi = (float(v) for v in value)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo < hi <= 1.0):
        return (f"celtex:modelRange must be (lo, hi) with 0 <= lo < hi <= 1 (fractions of the model marker's "
                f"length), got ({lo:g}, {hi:g}); to run the stroke the other way set celtex:reverse")
    return None


def define_pair(stage, path: str, *, drawing: str, model: str | None = None, weight: float = 1.0,
                reverse: bool | None = None, model_range: tuple[float, float] | None = None):
    """Author a marker pair in a markers layer (the form :func:`read_pairs` reads): the model
    marker's selector (``celtex:model``; pass None to time-sample it yourself), the drawing
    stroke (``celtex:drawing``) and the pair's weight w_i of eq. (4); where given, the
    stroke's direction along the model marker (``celtex:reverse``) and the stretch of the
    model marker it covers (``celtex:modelRange``). Returns the prim."""
    from pxr import Gf, Sdf

    pair = stage.DefinePrim(path)
    selector = pair.CreateAttribute("celtex:model", Sdf.ValueTypeNames.String)
    if model is not None:
        selector.Set(model)
    pair.CreateRelationship("celtex:drawing").SetTargets([drawing])
    pair.CreateAttribute("celtex:weight", Sdf.ValueTypeNames.Float).Set(float(weight))
    if reverse is not None:
        pair.CreateAttribute(REVERSE_ATTR, Sdf.ValueTypeNames.Bool).Set(bool(reverse))
    if model_range is not None:
        if problem := _model_range_problem(model_range):
            raise ValueError(f"marker pair {path}: {problem}")
        pair.CreateAttribute(MODEL_RANGE_ATTR, Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(*map(float, model_range)))
    return pair


def read_pairs(stage, pairs_path: str, frame: float) -> list[PairSpec]:
    """The marker pairs at a frame: children of ``pairs_path`` with ``celtex:model`` (a model
    marker selector), ``celtex:drawing`` (a relationship to a stroke), ``celtex:weight``
    (> 0, default 1) and, where authored, ``celtex:reverse`` and ``celtex:modelRange``
    (:data:`REVERSE_ATTR`, :data:`MODEL_RANGE_ATTR`). A pair whose ``celtex:active`` is false at the frame is left out; a
    child with neither ``celtex:model`` nor ``celtex:drawing`` is no pair (a scope holding
    the curves of §6.3's extra markers, say) and is passed over."""
    from pxr import Usd

    time = Usd.TimeCode(frame)
    root = stage.GetPrimAtPath(pairs_path)
    if not root:
        raise BadInput(f"marker pairs prim {pairs_path} does not exist")
    pairs = []
    for prim in root.GetChildren():
        model = prim.GetAttribute("celtex:model")
        rel = prim.GetRelationship("celtex:drawing")
        if not model and not rel:
            continue
        active = prim.GetAttribute("celtex:active")
        if active and active.HasValue() and not active.Get(time):
            continue
        targets = rel.GetTargets() if rel else []
        if not model or not model.Get(time) or len(targets) != 1:
            raise BadInput(f"marker pair {prim.GetPath()} needs celtex:model (e.g. \"silhouette:0\") and one celtex:drawing target")
        attr = prim.GetAttribute("celtex:weight")
        weight = float(attr.Get(time)) if attr and attr.HasValue() else 1.0
        if not (np.isfinite(weight) and weight > 0.0):
            raise BadInput(f"marker pair {prim.GetPath()}: celtex:weight must be a positive number, got {weight:g}")
        reverse = prim.GetAttribute(REVERSE_ATTR)
        reverse = bool(reverse.Get(time)) if reverse and reverse.HasValue() else None
        model_range = prim.GetAttribute(MODEL_RANGE_ATTR)
        model_range = tuple(float(v) for v in model_range.Get(time)) if model_range and model_range.HasValue() else None
        if model_range is not None and (problem := _model_range_problem(model_range)):
            raise BadInput(f"marker pair {prim.GetPath()} on frame {frame:g}: {problem}")
        pairs.append(PairSpec(prim.GetName(), str(model.Get(time)), targets[0].name, weight,
                              str(prim.GetPath()), str(targets[0]), reverse, model_range))
    return pairs


def _ranked(markers: Sequence[MarkerCurve], label: str) -> list[MarkerCurve]:
    """The markers of one label, longest first (ties keep their order in the layer)."""
    return sorted((m for m in markers if m.label == label), key=lambda m: -m.length())


def model_selectors(markers: Sequence[MarkerCurve]) -> list[tuple[str, MarkerCurve]]:
    """Every model marker of a frame with the selector that names it (``silhouette:0``,
    ``border:u0:1``): the same rule :func:`select_model_marker` resolves, so a selector listed
    here is the marker a pair naming it gets. Silhouettes first, then the borders (u0, u1,
    v0, v1), then any other label."""
    labels = sorted(dict.fromkeys(m.label for m in markers),
                    key=lambda label: MODEL_LABELS.index(label) if label in MODEL_LABELS else len(MODEL_LABELS))
    return [(f"{label}:{i}", m) for label in labels for i, m in enumerate(_ranked(markers, label))]


#: The forms of a pair's ``celtex:model``: a detected marker's label with an optional index,
#: or :data:`ST_PREFIX` and a curve prim.
SELECTOR = re.compile(rf"^(?:(?:{'|'.join(map(re.escape, MODEL_LABELS))})(?::\d+)?|{ST_PREFIX}\S.*)$")


def pair_problems(stage, pairs_path: str, where: str) -> list[str]:
    """What is wrong with the pairs under ``pairs_path`` on any frame, said once at load: a
    scope without pairs, a ``celtex:drawing`` naming no existing stroke, a ``celtex:model``
    of unknown form. ``where`` names the warp's relationship."""
    from pxr import Usd

    root = stage.GetPrimAtPath(pairs_path)
    if not root:
        return []  # reported as a missing relationship target
    problems, count = [], 0
    for prim in root.GetChildren():
        model, rel = prim.GetAttribute("celtex:model"), prim.GetRelationship("celtex:drawing")
        if not model and not rel:
            continue
        count += 1
        at = f"marker pair {prim.GetPath()}"
        targets = rel.GetTargets() if rel else []
        if len(targets) != 1:
            problems.append(f"{at}.celtex:drawing must target one stroke, e.g. </Markers/Strokes/outline>")
        elif not stage.GetPrimAtPath(targets[0]):
            problems.append(f"{at}.celtex:drawing: the stroke {targets[0]} does not exist; draw it, or point "
                            "the pair at a stroke that does")
        times = model.GetTimeSamples() if model else []
        selectors = {model.Get(Usd.TimeCode(t)) for t in times} if times else {model.Get() if model else None}
        for selector in sorted(selectors, key=str):
            if not isinstance(selector, str) or not SELECTOR.match(selector):
                problems.append(f"{at}.celtex:model: {selector!r} is no model marker selector; one of "
                                f"{'|'.join(MODEL_LABELS)} with an optional :N (N-th longest), or {ST_PREFIX}<curve prim>")
        model_range = prim.GetAttribute(MODEL_RANGE_ATTR)
        if model_range and model_range.HasValue():
            times = model_range.GetTimeSamples()
            values = [model_range.Get(Usd.TimeCode(t)) for t in times] if times else [model_range.Get()]
            for problem in dict.fromkeys(filter(None, map(_model_range_problem, values))):
                problems.append(f"{at}.{problem}")
    if count == 0:
        layer = root.GetPrimStack()[0].layer
        problems.append(
            f"{where}: no marker pairs under {pairs_path} (in {layer.realPath or layer.identifier}): author one per "
            "feature, a rough stroke over the ink (a BasisCurves under /Markers/Strokes) and a pair naming it, e.g. "
            'def "outline" { string celtex:model = "silhouette:0"  rel celtex:drawing = </Markers/Strokes/outline> }')
    return problems


#: A silhouette whose st lies this close to a border's value (u or v = 0 or 1) along a stretch
#: of it lies on that border there: the silhouette stage's parameter tolerance (§4.1).
ON_BORDER_TOLERANCE = 0.05
#: ... along at least this many image pixels: a stretch a stroke can be paired with.
ON_BORDER_MIN_PX = 8.0


def on_border_length(marker: MarkerCurve, border: str, *, periodic: tuple[bool, bool] = (False, False),
                     samples: int = 256) -> float:
    """How many image pixels of a marker lie on the border ``border`` (``border:u0`` ...):
    the length of its stretches whose st is within :data:`ON_BORDER_TOLERANCE` of the
    border's value (none on an axis that wraps: it has no border)."""
    axis, value = divmod(BORDER_LABELS.index(border), 2)
    if periodic[axis]:
        return 0.0
    t = np.linspace(0.0, 1.0, samples, endpoint=not marker.closed)
    xy, st = marker.evaluate(t), marker.evaluate_st(t)
    on = np.abs(st[:, axis] - value) <= ON_BORDER_TOLERANCE
    if marker.closed:
        xy, on = np.vstack([xy, xy[:1]]), np.append(on, on[0])
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    return float(steps[on[:-1] & on[1:]].sum())


def edge_on_silhouettes(markers: Sequence[MarkerCurve], border: str, *,
                        periodic: tuple[bool, bool] = (False, False)) -> list[MarkerCurve]:
    """The silhouettes that answer to a border's name (``border:u0`` ...): those lying on it
    along :data:`ON_BORDER_MIN_PX` or more (:func:`on_border_length`), the longest such
    stretch first. A border seen edge-on is found as part of the outline, labelled a
    silhouette."""
    along = [(on_border_length(m, border, periodic=periodic), k) for k, m in enumerate(markers) if m.label == SILHOUETTE]
    return [markers[k] for length, k in sorted(along, key=lambda a: -a[0]) if length >= ON_BORDER_MIN_PX]


def border_aliases(markers: Sequence[MarkerCurve], *,
                   periodic: tuple[bool, bool] = (False, False)) -> list[tuple[str, MarkerCurve]]:
    """The border selectors that name silhouettes (:func:`edge_on_silhouettes`), as
    :func:`select_model_marker` resolves them: each border's after the markers labelled with
    it, e.g. ``border:v0:0`` for a silhouette when the frame has no marker labelled ``border:v0``."""
    return [(f"{border}:{len(_ranked(markers, border)) + i}", m) for border in BORDER_LABELS
            for i, m in enumerate(edge_on_silhouettes(markers, border, periodic=periodic))]


def select_model_marker(markers: Sequence[MarkerCurve], selector: str, frame: float, *,
                        periodic: tuple[bool, bool] = (False, False)) -> MarkerCurve:
    """The model marker a selector names: ``<label>[:<index>]``, index 0 being the longest
    marker of that label on the frame (``silhouette:0``, ``border:u0``, ``border:u0:1``).

    A border seen edge-on is found as part of the outline, labelled a silhouette; such a
    silhouette answers to the border's name too: after the markers labelled with the border
    (so their indices never change), a border selector counts the silhouettes that lie on
    that border (:func:`edge_on_silhouettes`; every such name: :func:`border_aliases`). The
    pair's stroke then covers the stretch it runs along (``celtex.nodes.warp_pairs``)."""
    label, _, index = selector.rpartition(":") if selector.rsplit(":", 1)[-1].isdigit() else (selector, "", "0")
    candidates = _ranked(markers, label)
    if label in BORDER_LABELS and int(index) >= len(candidates):
        candidates += edge_on_silhouettes(markers, label, periodic=periodic)
    if int(index) >= len(candidates):
        found = ", ".join(sorted({m.label for m in markers})) or "none"
        raise BadInput(f"no model marker {selector!r} on frame {frame:g} ({len(candidates)} with label {label!r}; "
                       f"labels found: {found})")
    return candidates[int(index)]


def read_curve_points(stage, path: str, pairs_path: str, frame: float, what: str) -> tuple[np.ndarray, bool]:
    """The points (n, 2) of a linear ``BasisCurves`` at the frame (x, y; z ignored) and
    whether it is closed (``wrap = "periodic"``): the st curve of an extra marker or the
    one-point stroke of a marker point (§6.3).

    It must lie under the pairs scope: the warp's cache key holds that scope's values (and
    the model's, the camera's, its upstream markers'), so a curve elsewhere could change
    without the warp noticing.
    """
    from pxr import Sdf, Usd, UsdGeom

    if not Sdf.Path.IsValidPathString(path):
        raise BadInput(f"{what}: {path!r} is not a prim path")
    if not Sdf.Path(path).HasPrefix(Sdf.Path(pairs_path)):
        raise BadInput(f"{what}: {path} must lie under the marker pairs scope {pairs_path} "
                       "(the warp's cache key covers that scope, not prims elsewhere)")
    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsA(UsdGeom.BasisCurves):
        raise BadInput(f"{what}: {path} is not a BasisCurves prim")
    curves = UsdGeom.BasisCurves(prim)
    if curves.GetTypeAttr().Get() != UsdGeom.Tokens.linear:
        raise BadInput(f"{what}: {path} must be a linear BasisCurves")
    points = curves.GetPointsAttr().Get(Usd.TimeCode(frame))
    xy = np.asarray(points if points is not None else [], dtype=np.float64).reshape(-1, 3)[:, :2]
    if len(xy) == 0:
        raise BadInput(f"{what}: {path} has no points on frame {frame:g}")
    if not np.all(np.isfinite(xy)):
        raise BadInput(f"{what}: {path} has NaN or infinite points on frame {frame:g}")
    return xy, curves.GetWrapAttr().Get() == UsdGeom.Tokens.periodic


# ------------------------------------------------------------------------ auto marks

#: On a stroke or pair: who made it. ``"auto"``: ``celtex markers auto``; absent: a person.
ORIGIN_ATTR = "celtex:origin"
AUTO_ORIGIN = "auto"
#: On an auto stroke, per frame: the share of the model marker's curve that found ink.
CONFIDENCE_ATTR = "celtex:confidence"
#: On an auto stroke, per frame: the mean distance (px) the snapped curve lies from the model's.
MEAN_SHIFT_ATTR = "celtex:meanShift"
ACTIVE_ATTR = "celtex:active"


def origin_of(prim) -> str | None:
    """A stroke's or pair's ``celtex:origin`` (``"auto"``), None where a person made it."""
    attr = prim.GetAttribute(ORIGIN_ATTR) if prim else None
    return str(attr.Get()) if attr and attr.HasAuthoredValue() else None


def _set_on_frame(attr, frame: float, value, frames: Sequence[int], fill) -> None:
    """Set ``attr`` at ``frame``; an attribute not yet time-sampled first gets a sample on
    every frame of ``frames`` (its present value, else ``fill``), since a held sample would
    otherwise carry this frame's value onto every other frame."""
    if attr.GetNumTimeSamples() == 0:
        present = attr.Get() if attr.HasAuthoredValue() else fill
        for f in frames:
            attr.Set(present, float(f))
    attr.Set(value, float(frame))


def clear_stroke_frames(stroke, frames: Sequence[int]) -> None:
    """No points on any of ``frames`` (a stroke absent there), for a stroke about to be
    written frame by frame with :func:`set_stroke_points`."""
    for f in frames:
        set_stroke_points(stroke, f, [])


def set_pair_active(pair, frame: float, active: bool, frames: Sequence[int]) -> None:
    """Switch a pair on or off on one frame (``celtex:active``, read by :func:`read_pairs`),
    keeping its state on the other ``frames``."""
    from pxr import Sdf

    attr = pair.GetAttribute(ACTIVE_ATTR) or pair.CreateAttribute(ACTIVE_ATTR, Sdf.ValueTypeNames.Bool)
    _set_on_frame(attr, frame, bool(active), frames, True)


def mark_auto(prim, frame: float | None = None, *, confidence: float | None = None,
              mean_shift: float | None = None, frames: Sequence[int] = ()) -> None:
    """Mark a stroke or pair as made by ``celtex markers auto`` and, on a frame, record its
    confidence (share of the model marker's curve on ink) and mean shift (px)."""
    from pxr import Sdf

    prim.CreateAttribute(ORIGIN_ATTR, Sdf.ValueTypeNames.String).Set(AUTO_ORIGIN)
    record_confidence(prim, frame, confidence=confidence, mean_shift=mean_shift, frames=frames)


def record_confidence(prim, frame: float | None, *, confidence: float | None = None,
                      mean_shift: float | None = None, frames: Sequence[int] = ()) -> None:
    """Record on a tool-made stroke's frame the share of its guide (the model marker's curve,
    or the carried stroke) that found ink and the mean distance (px) the snap moved it."""
    from pxr import Sdf

    for name, value in ((CONFIDENCE_ATTR, confidence), (MEAN_SHIFT_ATTR, mean_shift)):
        if value is not None:
            attr = prim.CreateAttribute(name, Sdf.ValueTypeNames.Float)
            _set_on_frame(attr, frame, float(value), frames, 0.0)


def read_auto_marks(prim, frame: float) -> tuple[float | None, float | None]:
    """An auto stroke's (confidence, mean shift) on a frame (None where not recorded)."""
    from pxr import Usd

    out = []
    for name in (CONFIDENCE_ATTR, MEAN_SHIFT_ATTR):
        attr = prim.GetAttribute(name)
        out.append(float(attr.Get(Usd.TimeCode(frame))) if attr and attr.HasAuthoredValue() else None)
    return out[0], out[1]


# --------------------------------------------------------------- keys and carried frames

#: On a stroke, per frame: the key frame its points there were carried from by ``celtex
#: markers carry``; the frame itself where they were not carried.
CARRIED_FROM_ATTR = "celtex:carriedFrom"
#: On a stroke, per frame: a digest of the points as a tool (``auto``, ``carry``) wrote them
#: there; ``""`` where a person did. Points that no longer match it were edited by hand.
WRITTEN_ATTR = "celtex:writtenDigest"
#: What made a stroke's points on a frame (:func:`frame_origin`).
HAND, AUTO, CARRIED = "hand", "auto", "carried"


def points_digest(xy) -> str:
    """A short digest of a stroke's points as stored (float32 x, y)."""
    import hashlib

    data = np.ascontiguousarray(np.asarray(xy, dtype=np.float32).reshape(-1, 2))
    return hashlib.sha1(data.tobytes()).hexdigest()[:16]


def _stored_points(prim, frame: float) -> np.ndarray:
    from pxr import Usd, UsdGeom

    points = UsdGeom.BasisCurves(prim).GetPointsAttr().Get(Usd.TimeCode(frame))
    return np.asarray(points if points is not None else [], dtype=np.float32).reshape(-1, 3)[:, :2]


def mark_written(stroke, frame: int, frames: Sequence[int], *, carried_from: int | None = None) -> None:
    """Record that a tool wrote the stroke's points on ``frame`` (set them first with
    :func:`set_stroke_points`): carried from key frame ``carried_from``, or made there (auto).

    Both attributes get a sample on every frame of ``frames`` the first time: ``carriedFrom``
    the frame itself, the digest that of the points already there on a stroke ``auto`` made
    before digests were kept (tool-made), else ``""`` (a person's)."""
    from pxr import Sdf

    prim = stroke.GetPrim()
    came = prim.GetAttribute(CARRIED_FROM_ATTR) or prim.CreateAttribute(CARRIED_FROM_ATTR, Sdf.ValueTypeNames.Int)
    digest = prim.GetAttribute(WRITTEN_ATTR) or prim.CreateAttribute(WRITTEN_ATTR, Sdf.ValueTypeNames.String)
    if came.GetNumTimeSamples() == 0:
        for f in frames:
            came.Set(int(f), float(f))
    if digest.GetNumTimeSamples() == 0:
        tool_made = origin_of(prim) == AUTO_ORIGIN
        for f in frames:
            xy = _stored_points(prim, f)
            digest.Set(points_digest(xy) if tool_made and len(xy) else "", float(f))
    came.Set(int(frame if carried_from is None else carried_from), float(frame))
    digest.Set(points_digest(_stored_points(prim, frame)), float(frame))


def frame_origin(stroke_prim, frame: int) -> tuple[str | None, int | None]:
    """What made a stroke's points on a frame, and the key frame they came from:
    (:data:`CARRIED`, K) carried from key frame K and untouched since; (:data:`AUTO`, frame)
    written there by ``auto`` and untouched since; (:data:`HAND`, frame) a person's, or a
    tool's points edited by hand since (the frame is a key now); (None, None) no points there."""
    from pxr import Usd

    xy = _stored_points(stroke_prim, frame)
    if len(xy) == 0:
        return None, None
    digest = stroke_prim.GetAttribute(WRITTEN_ATTR)
    if not digest or digest.GetNumTimeSamples() == 0:  # no digests kept: the prim's origin says
        return (AUTO if origin_of(stroke_prim) == AUTO_ORIGIN else HAND), frame
    if digest.Get(Usd.TimeCode(frame)) != points_digest(xy):
        return HAND, frame
    came = stroke_prim.GetAttribute(CARRIED_FROM_ATTR)
    key = int(came.Get(Usd.TimeCode(frame))) if came and came.HasValue() else frame
    return (AUTO, frame) if key == frame else (CARRIED, key)


def make_key(stroke, frame: int) -> None:
    """Record the stroke's points on ``frame`` as a person's (a key), e.g. once edited by hand."""
    prim = stroke.GetPrim()
    for name, value in ((CARRIED_FROM_ATTR, int(frame)), (WRITTEN_ATTR, "")):
        attr = prim.GetAttribute(name)
        if attr and attr.GetNumTimeSamples():
            attr.Set(value, float(frame))


def set_pair_model(pair, frame: float, selector: str, frames: Sequence[int]) -> None:
    """Name the model marker a pair pairs on one frame (``celtex:model``), keeping the other
    ``frames``' (a constant selector becomes time-sampled only when the frame's differs)."""
    attr = pair.GetAttribute("celtex:model")
    if attr.GetNumTimeSamples() == 0 and attr.Get() == selector:
        return
    _set_on_frame(attr, frame, selector, frames, selector)


def open_markers_file(path: Path):
    """The markers layer at ``path`` opened alone for authoring, and its stamp (size, mtime)
    for :func:`save_markers_file` to tell whether it changed on disk meanwhile."""
    from pxr import Usd

    stat = os.stat(path)
    return Usd.Stage.Open(str(path), Usd.Stage.LoadNone), (stat.st_size, stat.st_mtime_ns)


def save_markers_file(stage, path: Path, stamp: tuple[int, int]) -> Path:
    """Save an authored markers layer over ``path`` atomically (a temporary file in the same
    folder, then a rename), the previous file kept as ``<name>.bak``; refused (OSError) if
    the file changed on disk since :func:`open_markers_file` read it. Returns the backup."""
    path = Path(path)
    stat = os.stat(path)
    if (stat.st_size, stat.st_mtime_ns) != tuple(stamp):
        raise OSError(f"{path} changed on disk since it was read; not overwriting it (run again)")
    backup = path.with_name(path.name + ".bak")
    shutil.copy2(path, backup)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise OSError(f"cannot write {tmp}")
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return backup
