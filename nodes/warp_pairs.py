"""Marker pairs for the warp: a frame's pairs from the markers layer, sampled and oriented
(paper §4.2, §5.1, §5.3, §6.3).

A pair names a model marker (a detected one by its selector, or an extra marker or marker
point drawn on the model in parameter space, §6.3) and a drawing marker. Both are sampled
densely, resampled uniformly in their own image-space arc length (the paper's chord-length
parameterized markers) into :class:`~celtex.nodes.warp_equations.MarkerPairSamples`, and the
drawing marker is oriented (and for a closed pair phased) like the model marker
(:func:`align_pair`). :func:`frame_markers` assembles every pair of a frame; the warp's
equations are in :mod:`celtex.nodes.warp_equations`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol, Sequence

import numpy as np

from celtex.graph.errors import BadInput

from .camera import Camera
from .curves import MarkerCurve
from .markers_layer import ST_PREFIX, PairSpec, read_curve_points, select_model_marker
from .mesh import TriMesh
from .surface_lift import lift_st
from .warp_equations import Marker, MarkerPairSamples, MarkerPointSamples


def _polyline(name: str, what: str, points, cols: int) -> np.ndarray:
    """A polyline as float64 (n, cols) with at least two points, all finite, or a ValueError."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != cols:
        raise ValueError(f"marker {name!r}: the {what} polyline must have shape (n, {cols}), got {points.shape}")
    if len(points) < 2:
        raise ValueError(f"marker {name!r}: the {what} polyline has {len(points)} point(s); "
                         "a marker needs at least two")
    if not np.all(np.isfinite(points)):
        raise ValueError(f"marker {name!r}: the {what} polyline contains NaN or infinite values")
    return points


def _close(xy: np.ndarray, *values: np.ndarray) -> list[np.ndarray]:
    """A closed polyline's arrays with the closing point (a copy of the first) last, once."""
    if len(xy) > 2 and np.array_equal(xy[0], xy[-1]):
        xy, values = xy[:-1], [v[:-1] for v in values]
    return [np.vstack([a, a[:1]]) for a in (xy, *values)]


def _unwrap(st: np.ndarray, st_periodic: tuple[bool, bool]) -> np.ndarray:
    """st made continuous along a polyline in the directions that wrap at 1."""
    st = st.copy()
    for axis in np.flatnonzero(st_periodic):
        st[:, axis] = np.unwrap(st[:, axis], period=1.0)
    return st


def _arc_resample(xy: np.ndarray, values: Sequence[np.ndarray], samples: int, closed: bool,
                  name: str, what: str) -> list[np.ndarray]:
    """Resample ``values`` (arrays along the polyline ``xy``, closing point included when
    ``closed``) at ``samples`` points uniform in ``xy``'s arc length."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    if arc[-1] <= 0.0:
        raise ValueError(f"marker {name!r}: the {what} marker has zero length")
    t = np.arange(samples) / samples if closed else np.linspace(0.0, 1.0, samples)
    return [np.stack([np.interp(t * arc[-1], arc, v[:, c]) for c in range(v.shape[1])], axis=1)
            for v in values]


def _derivative(values: np.ndarray, closed: bool, periodic=(False, False)) -> np.ndarray:
    """d(values)/dk by central differences (periodic in k when closed, second order at open
    ends); differences in ``periodic`` columns are taken modulo 1 (st across a seam)."""
    if not closed:
        return np.gradient(values, axis=0, edge_order=2 if len(values) > 2 else 1)
    step = np.roll(values, -1, axis=0) - np.roll(values, 1, axis=0)
    for axis in np.flatnonzero(periodic):
        step[:, axis] = (step[:, axis] + 0.5) % 1.0 - 0.5
    return 0.5 * step


def pair_samples_from_polylines(
    name: str, model_xy, model_P, model_st, drawing_xy, *, samples: int = 256, weight: float = 1.0,
    closed: bool = False, align: bool = True, st_periodic: tuple[bool, bool] = (False, False),
    orientation: Orientation | None = None,
) -> MarkerPairSamples:
    """Uniform samples of a marker pair from dense polylines (paper §4.2, §5.3).

    Each curve is parameterized by its own image-space arc length (the paper's chord-length
    parameterized markers), so M(t) and D(t) are the points at the same fraction t of their
    lengths. ``model_P`` (n, 3) and ``model_st`` (n, 2) ride along the model polyline
    ``model_xy`` (n, 2) and are interpolated at the same places. Tangents are central
    differences of the resampled points.

    Parameters
    ----------
    name : str
        The pair's name, for error messages.
    model_xy, model_P, model_st : (n, 2), (n, 3), (n, 2)
        The model marker's screen polyline and, per point, its surface point and st.
    drawing_xy : (m, 2)
        The drawing marker's polyline.
    samples : int
        S, the number of uniform samples of each curve.
    weight : float
        w_i of eq. (4).
    closed : bool
        Whether both markers are closed curves (a repeated closing point is dropped).
    align : bool
        Orient the drawing marker to the model's: an open pair by where the stroke's ends lie
        along the model marker, over the stretch they cover (:func:`open_orientation`), a
        closed one in direction and phase by :func:`align_pair`.
    st_periodic : (bool, bool)
        Whether u, v wrap at 1 (a uv-sphere's u): st is then interpolated and differenced
        across the seam, and returned in [0, 1).
    orientation : Orientation, optional
        An open pair's orientation, if already found (``align`` then uses it).

    Returns
    -------
    MarkerPairSamples
    """
    if samples < 2:
        raise ValueError(f"marker {name!r}: samples must be at least 2, got {samples}")
    model_xy = _polyline(name, "model", model_xy, 2)
    model_P = _polyline(name, "model 3-D", model_P, 3)
    model_st = _polyline(name, "model st", model_st, 2)
    drawing_xy = _polyline(name, "drawing", drawing_xy, 2)
    if not len(model_P) == len(model_st) == len(model_xy):
        raise ValueError(f"marker {name!r}: model_xy, model_P and model_st must have one row per model point, "
                         f"got {len(model_xy)}, {len(model_P)} and {len(model_st)}")
    if closed:
        model_xy, model_P, model_st = _close(model_xy, model_P, model_st)
        (drawing_xy,) = _close(drawing_xy)
    st = _unwrap(model_st, st_periodic)
    if align and not closed:
        for what, xy in (("model", model_xy), ("drawing", drawing_xy)):
            if _arc_length(xy)[-1] <= 0.0:
                raise ValueError(f"marker {name!r}: the {what} marker has zero length")
        orientation = orientation or open_orientation(model_xy, drawing_xy)
        model_xy, model_P, st = _arc_stretch(model_xy, [model_xy, model_P, st], *orientation.model_range)
        drawing_xy = drawing_xy[::-1] if orientation.reverse else drawing_xy
    m_xy, m_P, m_st = _arc_resample(model_xy, [model_xy, model_P, st], samples, closed, name, "model")
    st_tangent = _derivative(m_st, closed, st_periodic)
    m_st[:, list(np.flatnonzero(st_periodic))] %= 1.0
    (d_xy,) = _arc_resample(drawing_xy, [drawing_xy], samples, closed, name, "drawing")
    pair = MarkerPairSamples(
        name=name, model_xy=m_xy, model_tangent=_derivative(m_xy, closed), model_P=m_P, model_st=m_st,
        model_st_tangent=st_tangent, drawing_xy=d_xy, drawing_tangent=_derivative(d_xy, closed),
        weight=weight, closed=closed,
    )
    return align_pair(pair) if align and closed else pair


def align_pair(pair: MarkerPairSamples, *, reverse: bool | None = None) -> MarkerPairSamples:
    """Orient a closed pair's drawing marker like its model marker and choose its phase.

    Both sample sets are normalised (centroid removed, divided by their RMS radius) so that
    only shape and placement along the curve count. The drawing marker takes, over both
    orientations (or the one ``reverse`` names) and all S cyclic shifts, the one with the
    lowest summed squared distance sum_k |m_k - d_k|^2 (the shifts' costs come from one FFT
    cross-correlation, the samples seen as complex numbers). A shift by whole samples keeps
    t_k uniform, so the phase is resolved to 1/S. (An open pair is oriented before it is
    sampled, from where its stroke's ends lie: :func:`open_orientation`.)

    Returns the pair with ``drawing_xy`` and ``drawing_tangent`` reordered (a reversed
    marker's tangents are negated); the model marker is untouched.
    """
    if not pair.closed:
        raise ValueError(f"marker {pair.name!r}: align_pair phases closed pairs; an open pair is oriented by "
                         "open_orientation before it is sampled")

    def normalised(xy: np.ndarray) -> np.ndarray:
        centred = xy - xy.mean(axis=0)
        z = centred[:, 0] + 1j * centred[:, 1]
        return z / np.sqrt(np.mean(np.abs(z) ** 2))

    m, d = normalised(pair.model_xy), normalised(pair.drawing_xy)
    xy, tangent = pair.drawing_xy, pair.drawing_tangent
    candidates = [(xy, tangent), (xy[::-1], -tangent[::-1])]
    # Re sum_j conj(m_j) d_(j+k): the larger, the smaller sum_j |m_j - d_(j+k)|^2
    scores = [np.real(np.fft.ifft(np.conj(np.fft.fft(m)) * np.fft.fft(dz))) for dz in (d, d[::-1])]
    if reverse is not None:
        scores[int(not reverse)] = np.full(len(m), -np.inf)
    best = int(np.argmax([s.max() for s in scores]))
    shift = int(np.argmax(scores[best]))
    xy, tangent = (np.roll(a, -shift, axis=0) for a in candidates[best])
    return replace(pair, drawing_xy=np.ascontiguousarray(xy), drawing_tangent=np.ascontiguousarray(tangent))


#: A near tie: the ends of a stroke lie closer together along its model marker than this
#: share of the stroke's own length, so which way the stroke runs is in doubt.
NEAR_TIE = 0.25
#: An end of a stroke that stops short of its model marker's end by less than this share of
#: the stroke's length is taken to reach it: a roughly posed model's markers end that far from
#: the drawing's (on the carpet shot, up to 0.42: a crouch squashes a border the model shows
#: whole), while a stroke over a third of a marker stops short by twice its length.
REACH = 0.5


@dataclass(frozen=True)
class Orientation:
    """How an open pair's drawing marker lies along its model marker, so that M(t) and D(t)
    of §5.1 run the same way over the same stretch.

    Attributes
    ----------
    reverse : bool
        The stroke runs against the model marker's order (its points are taken backwards).
    model_range : (float, float)
        The stretch of the model marker the pair covers, as arclength fractions lo < hi (on a
        closed model marker, :func:`loop_stretch`, lo > hi where it passes the first point).
    ends : (float, float)
        Where the stroke's first and last points lie along the model marker: the arclength
        fractions of their closest points in the image.
    margin : float
        How far apart those are along the model marker, as a share of the stroke's length:
        about 1 when the stroke runs along the model marker, 0 a tie.
    by : str
        What set the direction: ``"ends"``, ``"nearer ends"`` (a near tie: the stroke's ends
        matched to the nearer ends of the stretch) or ``"celtex:reverse"``.
    """

    reverse: bool
    model_range: tuple[float, float]
    ends: tuple[float, float]
    margin: float
    by: str

    @property
    def near_tie(self) -> bool:
        return self.margin < NEAR_TIE


def _arc_length(xy: np.ndarray) -> np.ndarray:
    """Cumulative image-space arc length along a polyline (n,), from 0."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])


def closest_fractions(xy: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``points`` (m, 2), the arclength fraction along the polyline ``xy`` (n, 2)
    of its closest point in the image, and its distance to it (both (m,))."""
    a, ab = xy[:-1], np.diff(xy, axis=0)
    seg = np.einsum("nc,nc->n", ab, ab)
    rel = points[:, None, :] - a[None]                                      # (m, n - 1, 2)
    t = np.clip(np.einsum("mnc,nc->mn", rel, ab) / np.where(seg > 0, seg, 1.0), 0.0, 1.0)
    gap = np.linalg.norm(rel - t[..., None] * ab, axis=2)
    k = np.argmin(gap, axis=1)
    rows = np.arange(len(points))
    arc = _arc_length(xy)
    return (arc[k] + t[rows, k] * np.sqrt(seg[k])) / arc[-1], gap[rows, k]


def open_orientation(model_xy: np.ndarray, drawing_xy: np.ndarray, *, reverse: bool | None = None,
                     model_range: tuple[float, float] | None = None) -> Orientation:
    """Which way an open stroke runs along its model marker, and over what stretch (§5.1).

    The stroke's first and last points are put on the model marker at their closest points
    in the image, at arclength fractions f0 and f1. The stroke runs along the model marker
    when f0 < f1 and against it when f0 > f1, and it covers the stretch between them, so a
    stroke over part of a model marker (a border partly hidden in the drawing) is paired with
    that part only; an end that stops short of the model marker's end by less than
    :data:`REACH` of the stroke's length is taken to reach it. Unlike a best fit of the two
    shapes, this cannot turn a short stroke round: only where its ends lie counts.

    When f0 and f1 lie closer together than :data:`NEAR_TIE` of the stroke's length (a
    stroke across the marker, or far from it), they say little: the stroke is then paired
    with the whole model marker, its ends matched to the nearer ends of the marker.
    ``model_range`` (lo < hi, arclength fractions) gives the stretch instead, and
    ``reverse`` the direction (the pair's ``celtex:modelRange`` and ``celtex:reverse``).
    """
    model_xy, drawing_xy = np.asarray(model_xy, np.float64), np.asarray(drawing_xy, np.float64)
    (f0, f1), _ = closest_fractions(model_xy, drawing_xy[[0, -1]])
    model_length, stroke_length = _arc_length(model_xy)[-1], _arc_length(drawing_xy)[-1]
    margin = abs(f1 - f0) * model_length / stroke_length
    near_tie = margin < NEAR_TIE
    if model_range is not None:
        lo, hi = model_range
    elif near_tie:
        lo, hi = 0.0, 1.0
    else:
        reach = REACH * stroke_length / model_length
        lo, hi = min(f0, f1), max(f0, f1)
        lo, hi = (0.0 if lo < reach else lo), (1.0 if 1.0 - hi < reach else hi)
    if reverse is not None:
        by = "celtex:reverse"
    elif not near_tie:
        reverse, by = bool(f0 > f1), "ends"
    else:
        arc = _arc_length(model_xy)
        ends = np.stack([np.interp(np.array([lo, hi]) * arc[-1], arc, model_xy[:, c]) for c in range(2)], axis=1)
        gaps = np.linalg.norm(drawing_xy[[0, -1], None] - ends[None], axis=2)   # (stroke end, model end)
        reverse, by = bool(gaps[0, 1] + gaps[1, 0] < gaps[0, 0] + gaps[1, 1]), "nearer ends"
    return Orientation(bool(reverse), (float(lo), float(hi)), (float(f0), float(f1)), float(margin), by)


def _arc_stretch(xy: np.ndarray, values: Sequence[np.ndarray], lo: float, hi: float) -> list[np.ndarray]:
    """``values`` (arrays along the polyline ``xy``) over its stretch between arclength
    fractions ``lo`` < ``hi``, the two ends interpolated."""
    arc = _arc_length(xy)
    a, b = lo * arc[-1], hi * arc[-1]
    at = np.concatenate([[a], arc[(arc > a) & (arc < b)], [b]])
    return [np.stack([np.interp(at, arc, v[:, c]) for c in range(v.shape[1])], axis=1) for v in values]


@dataclass(frozen=True, eq=False)
class ModelPolyline:
    """A model marker as a dense polyline: screen points ``xy`` (n, 2) and, under each, the
    surface point ``P`` (n, 3) and its ``st`` (n, 2); ``closed`` for a loop."""

    xy: np.ndarray
    P: np.ndarray
    st: np.ndarray
    closed: bool


def lifted_marker(name: str, st, closed: bool, mesh: TriMesh, camera: Camera, *, dense: int) -> ModelPolyline:
    """An extra marker drawn on the model in parameter space (§6.3) as a model polyline.

    The st polyline (its closing segment too when ``closed``) is resampled at ``dense``
    points uniform in st arc length, lifted onto the undeformed mesh
    (:func:`~celtex.nodes.surface_lift.lift_st`) and projected with the frame's camera, so it
    enters :func:`pair_samples_from_polylines` like a detected marker. st is interpolated as
    written: a curve crossing a periodic seam is written with u running past 1.
    """
    (st,) = _close(st) if closed else [st]
    (st_dense,) = _arc_resample(st, [st], dense, closed, name, "model st")
    P = lift_st(mesh, st_dense)
    return ModelPolyline(camera.project(P)[0], P, st_dense, closed)


def marker_point(spec: PairSpec, st, drawing_xy, mesh: TriMesh, camera: Camera) -> MarkerPointSamples:
    """A §6.3 marker point: the model point at ``st`` (2,), lifted and projected, pinned to
    the drawing point ``drawing_xy`` (2,) with one coordinate system (a translation)."""
    P = lift_st(mesh, np.reshape(st, (1, 2)))
    return MarkerPointSamples(spec.name, model_xy=camera.project(P)[0][0], model_P=P[0],
                              drawing_xy=drawing_xy, weight=spec.weight)


class Reporter(Protocol):
    """Where pairing reports what it chose: a node's context (``ctx.note``, ``ctx.warn``)."""

    def note(self, text: str, where: tuple[float, float] | None = None, subject: str | None = None) -> None: ...

    def warn(self, text: str, where: tuple[float, float] | None = None, subject: str | None = None) -> None: ...


def _describe(spec: PairSpec, o: Orientation) -> str:
    """One pair's orientation in a user's words, for the node's messages."""
    lo, hi = o.model_range
    how = "against" if o.reverse else "along"
    stretch = "all" if (lo, hi) == (0.0, 1.0) else f"{lo:.2f}-{hi:.2f}"
    source = {"ends": f"ends at {o.ends[0]:.2f}, {o.ends[1]:.2f}, margin {o.margin:.2f}",
              "celtex:reverse": "celtex:reverse"}.get(o.by, o.by)
    return f"{spec.name} {how} {spec.model} ({stretch}; {source})"


def loop_stretch(model: ModelPolyline, drawing_xy: np.ndarray, *, reverse: bool | None = None,
                 model_range: tuple[float, float] | None = None) -> tuple[ModelPolyline, Orientation]:
    """The stretch of a closed model marker that an open stroke runs along, as an open model
    marker (a silhouette of which the drawing shows only part, or a border seen edge-on within
    the outline).

    As for :func:`open_orientation`, the stroke's ends are put on the loop at their closest
    points, f0 and f1; of the two arcs between them the stroke covers the one its middle lies
    along, and runs along the loop's order when that arc goes from f0 forward to f1.
    ``reverse`` picks the other arc's direction instead; ``model_range`` (lo < hi, fractions of
    the loop's arc length from its first point) gives the stretch. Returns the stretch, which
    runs in the loop's order, and the orientation (its ``model_range`` the stretch's ends on
    the loop: lo > hi where it passes the loop's first point).
    """
    xy, P, st = (np.vstack([a, a[:1]]) for a in (model.xy, model.P, model.st))
    arc, stroke = _arc_length(xy), _arc_length(drawing_xy)
    middle = np.array([np.interp(0.5 * stroke[-1], stroke, drawing_xy[:, c]) for c in range(2)])
    (f0, fm, f1), _ = closest_fractions(xy, np.stack([drawing_xy[0], middle, drawing_xy[-1]]))
    span = (f1 - f0) % 1.0
    if reverse is None:
        reverse, by = bool((fm - f0) % 1.0 > span), "ends"
    else:
        by = "celtex:reverse"
    begin, span = (f1, 1.0 - span) if reverse else (f0, span)
    if model_range is not None:
        begin, span = model_range[0], model_range[1] - model_range[0]
    margin = span * arc[-1] / stroke[-1]
    # the loop twice round, so that a stretch past its first point is one piece
    twice = [np.vstack([a, a[1:]]) for a in (xy, P, st)]
    cut = _arc_stretch(twice[0], twice, begin / 2.0, (begin + span) / 2.0)
    orientation = Orientation(bool(reverse), (float(begin), float((begin + span) % 1.0 if span < 1 else 1.0)),
                              (float(f0), float(f1)), float(margin), by)
    return ModelPolyline(*cut, closed=False), orientation


def pair_samples(spec: PairSpec, model: MarkerCurve | ModelPolyline, drawing: MarkerCurve, *, samples: int,
                 periodic: tuple[bool, bool], frame: float = 0.0,
                 report: Reporter | None = None) -> tuple[MarkerPairSamples, Orientation | None]:
    """Sample a model marker (a detected one, or a lifted §6.3 extra marker) and its drawing
    marker densely and build the pair (§5.3), with the open stroke's orientation.

    An open stroke on an open model marker is oriented by :func:`open_orientation` from the
    pair's ``reverse`` and ``model_range`` where authored, over the whole marker for a §6.3
    extra marker (drawn in st for this stroke); on a closed model marker it covers the stretch
    :func:`loop_stretch` finds. A near tie is a warning to ``report`` naming the pair and
    frame. A closed stroke on a closed model marker is phased by :func:`align_pair` (in the
    direction ``reverse`` names, if any).
    """
    if drawing.closed and not model.closed:
        raise BadInput(f"marker pair {spec.name!r}: the model marker {spec.model!r} is open, the drawing marker "
                       f"{spec.drawing!r} is closed on frame {frame:g}: a closed stroke needs a closed model marker")
    if model.closed and drawing.closed and spec.model_range is not None:
        raise BadInput(f"marker pair {spec.name!r}: celtex:modelRange names the stretch an open stroke covers, but "
                       f"the drawing marker {spec.drawing!r} is closed on frame {frame:g}")
    dense = max(4 * samples, 512)
    if isinstance(model, MarkerCurve):
        t = np.linspace(0.0, 1.0, dense, endpoint=not model.closed)
        model = ModelPolyline(model.evaluate(t), model.evaluate_P(t), model.evaluate_st(t), model.closed)
    drawing_xy = drawing.evaluate(np.linspace(0.0, 1.0, dense, endpoint=not drawing.closed))
    orientation, loop = None, model.closed and not drawing.closed
    try:
        if loop:
            model, orientation = loop_stretch(model, drawing_xy, reverse=spec.reverse, model_range=spec.model_range)
            stretch = replace(orientation, model_range=(0.0, 1.0))
        elif not model.closed:
            extra = spec.model.startswith(ST_PREFIX)
            orientation = stretch = open_orientation(
                model.xy, drawing_xy, reverse=spec.reverse,
                model_range=(0.0, 1.0) if extra and spec.model_range is None else spec.model_range)
        if orientation is not None and orientation.near_tie and spec.reverse is None and report is not None:
            gap = orientation.margin * _arc_length(drawing_xy)[-1]
            how = ("paired with the whole marker, end to nearer end" if spec.model_range is None and not loop
                   else "paired as found")
            report.warn(f"marker pair {spec.name!r} on frame {frame:g}: the ends of stroke {spec.drawing!r} lie "
                        f"{gap:.1f} px apart along the model marker {spec.model!r} ({orientation.margin:.2f} of "
                        f"the stroke's length), so which way it runs is a near tie: {how}; set celtex:reverse "
                        "(and celtex:modelRange) on the pair to say", where=tuple(drawing_xy[0]), subject=spec.name)
        pair = pair_samples_from_polylines(
            spec.name, model.xy, model.P, model.st, drawing_xy, samples=samples, weight=spec.weight,
            closed=model.closed, st_periodic=periodic, align=not model.closed,
            orientation=None if orientation is None else stretch)
        if model.closed:
            pair = align_pair(pair, reverse=spec.reverse)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    return pair, orientation


def frame_markers(stage, specs: Sequence[PairSpec], pairs_path: str, frame: float, *,
                  model_markers: Sequence[MarkerCurve], drawing_markers: dict[str, MarkerCurve],
                  mesh: TriMesh, camera: Camera, samples: int, periodic: tuple[bool, bool],
                  report: Reporter | None = None) -> list[Marker]:
    """Every pair of a frame as warp markers (§5.2, §6.3).

    A pair's model side is a detected marker (:func:`select_model_marker`) or, with
    :data:`ST_PREFIX`, a linear BasisCurves of (u, v, 0) points under the pairs scope (its
    path absolute, or relative to the pair prim): with two or more points an extra marker
    (:func:`lifted_marker`), paired with its drawing marker like any other; with one point a
    marker point (:func:`marker_point`), whose drawing side is a one-point stroke under the
    pairs scope read as drawn (not traced: the trace snaps curves, not points).

    How each open pair was oriented (:func:`pair_samples`) goes to ``report`` as one note for
    the frame, near ties as warnings.
    """
    from pxr import Sdf

    markers: list[Marker] = []
    oriented: list[str] = []
    for spec in specs:
        where = f"marker pair {spec.path}"
        try:
            if spec.model.startswith(ST_PREFIX):
                st_path = spec.model[len(ST_PREFIX):].strip()
                if Sdf.Path.IsValidPathString(st_path):
                    st_path = str(Sdf.Path(st_path).MakeAbsolutePath(Sdf.Path(spec.path)))
                st, closed = read_curve_points(stage, st_path, pairs_path, frame, f"{where}: celtex:model")
                if len(st) == 1:
                    xy, _ = read_curve_points(stage, spec.drawing_path, pairs_path, frame,
                                              f"{where}: the drawing point of a marker point")
                    if len(xy) != 1:
                        raise BadInput(f"{where}: a marker point's drawing stroke {spec.drawing_path} must have one "
                                       f"point, it has {len(xy)} on frame {frame:g}")
                    markers.append(marker_point(spec, st[0], xy[0], mesh, camera))
                    continue
                model = lifted_marker(spec.name, st, closed, mesh, camera, dense=max(4 * samples, 512))
            else:
                model = select_model_marker(model_markers, spec.model, frame, periodic=periodic)
        except (BadInput, ValueError) as exc:
            message = str(exc)
            raise BadInput(message if message.startswith(where) else f"{where}: {message}") from None
        if spec.drawing not in drawing_markers:
            raise BadInput(f"{where} names drawing stroke {spec.drawing_path}, which has no points on frame {frame:g}")
        pair, orientation = pair_samples(spec, model, drawing_markers[spec.drawing], samples=samples,
                                         periodic=periodic, frame=frame, report=report)
        markers.append(pair)
        if orientation is not None:
            oriented.append(_describe(spec, orientation))
    if oriented and report is not None:
        report.note("open pairs run along or against their model markers, over the stretch their strokes' ends "
                    "cover: " + "; ".join(oriented))
    return markers
