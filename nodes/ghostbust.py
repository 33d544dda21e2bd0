"""Ghostbusting: split and trim model markers where they cross on the model (paper §4.3).

Feature lines that cross make a warp disagree with itself ("ghosts", Beier and Neely). For
celtex's warp only crossings *on the model* are dangerous; markers that cross in the image
but lie far apart on the model are benign and stay (§4.3, Figure 5). A crossing is found in
the image on densely sampled polylines of the markers, and judged in parameter space: the
two markers' ``st`` at the crossing (periodic directions compared modulo 1) closer than
``st_tolerance``, on the same model (texture id), make it dangerous.

At a dangerous crossing both markers are split so that they meet only at end points, and
each piece is trimmed ``trim`` pixels back from the crossing so the pieces do not touch
(§4.3). A uniform B-spline cannot be split exactly into uniform B-splines (knot insertion
makes its knots non-uniform), so every piece is **refitted**: its stretch of the original
curve (image, ``st`` and ``P``) is sampled densely and fitted again (``celtex.nodes.fit``) to
within ``refit_error`` pixels. Markers without a dangerous crossing are returned untouched
(the same objects).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.nodes.curves import MarkerCurve
from celtex.nodes.fit import fit_points
from celtex.nodes.kinds import MARKERS
from celtex.nodes.markers_layer import read_marker_layer, write_marker_layer

DEFAULT_ST_TOLERANCE = 0.05
DEFAULT_TRIM = 3.0
DEFAULT_SPACING = 0.5
DEFAULT_REFIT_ERROR = 0.1


@dataclass(frozen=True)
class Crossing:
    """Where marker ``i`` at parameter ``t_i`` crosses marker ``j`` at ``t_j`` in the image (at ``xy``)."""

    i: int
    t_i: float
    j: int
    t_j: float
    xy: tuple[float, float]


def _samples(marker: MarkerCurve, spacing: float) -> np.ndarray:
    """Parameters of a dense polyline along ``marker``: about ``spacing`` px apart, closed loops closed."""
    polygon = np.concatenate([marker.xy, marker.xy[:1]]) if marker.closed else marker.xy
    bound = np.linalg.norm(np.diff(polygon, axis=0), axis=1).sum()  # the control polygon bounds the length
    n = max(8, int(np.ceil(bound / spacing)))
    return np.linspace(0.0, 1.0, n + 1)


def find_crossings(markers: list[MarkerCurve], *, spacing: float = DEFAULT_SPACING) -> list[Crossing]:
    """Every place where two markers (or a marker and itself) cross in the image.

    The markers are sampled about ``spacing`` px apart; candidate pairs of polyline segments
    come from a KD-tree over segment midpoints, and each pair is tested exactly
    (segment–segment intersection). Neighbouring segments of one marker are not a crossing.
    Crossings are reported with ``i <= j``, in order of (i, j, t_i).
    """
    if not spacing > 0:
        raise ValueError(f"spacing must be a positive number of pixels, got {spacing}")
    if not markers:
        return []
    ts = [_samples(m, spacing) for m in markers]
    pts = [m.evaluate(t) for m, t in zip(markers, ts)]
    owner = np.concatenate([np.full(len(t) - 1, k) for k, t in enumerate(ts)])
    index = np.concatenate([np.arange(len(t) - 1) for t in ts])
    count = np.array([len(t) - 1 for t in ts])[owner]
    a = np.concatenate([p[:-1] for p in pts])
    b = np.concatenate([p[1:] for p in pts])
    t0 = np.concatenate([t[:-1] for t in ts])
    t1 = np.concatenate([t[1:] for t in ts])
    length = np.linalg.norm(b - a, axis=1)
    pairs = cKDTree(0.5 * (a + b)).query_pairs(r=float(length.max()) + 1e-9, output_type="ndarray")
    if len(pairs) == 0:
        return []
    p, q = pairs[:, 0], pairs[:, 1]
    same = owner[p] == owner[q]
    gap = np.abs(index[p] - index[q])
    closed = np.array([m.closed for m in markers])[owner[p]]
    adjacent = same & ((gap <= 1) | (closed & (gap == count[p] - 1)))
    p, q = p[~adjacent], q[~adjacent]
    r, s = b[p] - a[p], b[q] - a[q]
    denom = r[:, 0] * s[:, 1] - r[:, 1] * s[:, 0]
    w = a[q] - a[p]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (w[:, 0] * s[:, 1] - w[:, 1] * s[:, 0]) / denom
        mu = (w[:, 0] * r[:, 1] - w[:, 1] * r[:, 0]) / denom
    hit = (denom != 0) & (lam >= 0) & (lam < 1) & (mu >= 0) & (mu < 1)
    p, q, lam, mu = p[hit], q[hit], lam[hit], mu[hit]
    ti = t0[p] + lam * (t1[p] - t0[p])
    tj = t0[q] + mu * (t1[q] - t0[q])
    xy = a[p] + lam[:, None] * r[hit]
    swap = owner[p] > owner[q]
    i = np.where(swap, owner[q], owner[p])
    j = np.where(swap, owner[p], owner[q])
    ti, tj = np.where(swap, tj, ti), np.where(swap, ti, tj)
    order = np.lexsort((ti, j, i))
    return [Crossing(int(i[k]), float(ti[k]), int(j[k]), float(tj[k]), (float(xy[k, 0]), float(xy[k, 1])))
            for k in order]


def st_distance(st_a: np.ndarray, st_b: np.ndarray, *, periodic: tuple[bool, bool] = (False, False)) -> np.ndarray:
    """Parameter-space distance between (N, 2) points, modulo 1 along periodic directions."""
    d = np.abs(np.asarray(st_a, dtype=np.float64) - np.asarray(st_b, dtype=np.float64))
    for axis in (0, 1):
        if periodic[axis]:
            d[:, axis] = np.mod(d[:, axis], 1.0)
            d[:, axis] = np.minimum(d[:, axis], 1.0 - d[:, axis])
    return np.linalg.norm(d, axis=1)


def dangerous_crossings(
    markers: list[MarkerCurve],
    crossings: list[Crossing],
    *,
    periodic: tuple[bool, bool] = (False, False),
    st_tolerance: float = DEFAULT_ST_TOLERANCE,
) -> list[Crossing]:
    """The crossings that are also crossings on the model: same texture id, ``st`` within tolerance."""
    out = []
    for c in crossings:
        mi, mj = markers[c.i], markers[c.j]
        if mi.texture_id != mj.texture_id:
            continue
        d = st_distance(mi.evaluate_st([c.t_i]), mj.evaluate_st([c.t_j]), periodic=periodic)[0]
        if d < st_tolerance:
            out.append(c)
    return out


def _kept_intervals(marker: MarkerCurve, cuts: list[float], trim: float) -> list[tuple[float, float]]:
    """The parameter intervals left after removing ``trim`` px either side of each cut."""
    cuts_t = np.asarray(cuts, dtype=np.float64)
    speed = np.linalg.norm(marker.tangent(cuts_t), axis=1)
    half = trim / np.maximum(speed, 1e-12)
    lo, hi = cuts_t - half, cuts_t + half
    if marker.closed:
        # unroll the loop once either side so removed intervals may wrap round t = 0 ≡ 1
        lo = np.concatenate([lo - 1, lo, lo + 1])
        hi = np.concatenate([hi - 1, hi, hi + 1])
    order = np.argsort(lo)
    lo, hi = lo[order], hi[order]
    # merge overlapping removed intervals
    merged: list[list[float]] = []
    for a, b in zip(lo, hi):
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    if marker.closed:
        # one period of kept stretches: from the end of each removal to the start of the next,
        # taking those whose start lies in [0, 1)
        kept = [(merged[k][1], merged[k + 1][0]) for k in range(len(merged) - 1) if 0.0 <= merged[k][1] < 1.0]
    else:
        edges = [(-np.inf, 0.0), *[(a, b) for a, b in merged], (1.0, np.inf)]
        kept = [(max(edges[k][1], 0.0), min(edges[k + 1][0], 1.0)) for k in range(len(edges) - 1)]
    return [(a, b) for a, b in kept if b > a]


def _unrolled(marker: MarkerCurve, t: np.ndarray) -> list[np.ndarray]:
    """xy and the companions at parameters that may run past the ends of a closed loop.

    A closed marker's parameter is taken modulo 1; its lifted ``st`` grows by ``st_wrap`` per
    lap, so a stretch across t = 0 ≡ 1 stays continuous.
    """
    laps = np.floor(t) if marker.closed else np.zeros_like(t)
    tm = t - laps
    values = [marker.evaluate(tm)]
    if marker.st is not None:
        values.append(marker.evaluate_st(tm) + laps[:, None] * marker.st_wrap)
    if marker.P is not None:
        values.append(marker.evaluate_P(tm))
    return values


def _piece_length(marker: MarkerCurve, t_lo: float, t_hi: float) -> float:
    xy = _unrolled(marker, np.linspace(t_lo, t_hi, 64))[0]
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def _refit_piece(marker: MarkerCurve, t_lo: float, t_hi: float, spacing: float, refit_error: float) -> MarkerCurve:
    n = max(8, int(np.ceil(_piece_length(marker, t_lo, t_hi) / spacing)) + 1)
    xy, *companions = _unrolled(marker, np.linspace(t_lo, t_hi, n))
    fit = fit_points(xy, closed=False, max_error=refit_error, companions=companions)
    fitted = list(fit.companions)
    st_ctrl = fitted.pop(0) if marker.st is not None else None
    p_ctrl = fitted.pop(0) if marker.P is not None else None
    return MarkerCurve(label=marker.label, closed=False, xy=fit.ctrl, st=st_ctrl, P=p_ctrl, texture_id=marker.texture_id)


def ghostbust(
    markers: list[MarkerCurve],
    *,
    periodic: tuple[bool, bool] = (False, False),
    st_tolerance: float = DEFAULT_ST_TOLERANCE,
    trim: float = DEFAULT_TRIM,
    spacing: float = DEFAULT_SPACING,
    refit_error: float = DEFAULT_REFIT_ERROR,
    min_length: float | None = None,
) -> list[MarkerCurve]:
    """Split and trim model markers at their dangerous crossings (§4.3).

    Parameters
    ----------
    markers : model markers (each with ``st``); drawing markers are refused.
    periodic : the model's periodic parameter directions (u, v).
    st_tolerance : parameter-space distance under which an image crossing is a crossing on the model.
    trim : pixels removed from each piece either side of a dangerous crossing.
    spacing : sampling step (pixels) for finding crossings and refitting pieces.
    refit_error : largest deviation (pixels) of a refitted piece from the original curve.
    min_length : pieces shorter than this (pixels; default ``2 * trim``) are dropped.

    Returns
    -------
    The markers in order, each one with a dangerous crossing replaced by its open pieces.
    """
    if not trim > 0 or not st_tolerance > 0 or not refit_error > 0:
        raise ValueError(f"trim, st_tolerance and refit_error must be positive, got {trim}, {st_tolerance}, {refit_error}")
    for k, m in enumerate(markers):
        if m.st is None:
            raise ValueError(f"marker {k} ({m.label!r}) has no st: ghostbusting needs model markers")
    min_length = 2 * trim if min_length is None else min_length
    danger = dangerous_crossings(markers, find_crossings(markers, spacing=spacing),
                                 periodic=periodic, st_tolerance=st_tolerance)
    cuts: dict[int, list[float]] = {}
    for c in danger:
        cuts.setdefault(c.i, []).append(c.t_i)
        cuts.setdefault(c.j, []).append(c.t_j)
    out = []
    for k, marker in enumerate(markers):
        if k not in cuts:
            out.append(marker)
            continue
        for lo, hi in _kept_intervals(marker, cuts[k], trim):
            if _piece_length(marker, lo, hi) >= min_length:
                out.append(_refit_piece(marker, lo, hi, spacing, refit_error))
    return out


class GhostbustNode(NodeType):
    """Model markers that cross on the model are split and trimmed (§4.3)."""

    name = "ghostbust"
    version = 1
    doc = "Split and trim model markers where they cross on the model; image-only crossings stay (§4.3)."
    inputs = (Input("markers", MARKERS, "model markers from fit"),)
    params = (
        Param("st_tolerance", "float", DEFAULT_ST_TOLERANCE, "parameter-space distance under which a crossing is on the model", range=(1e-6, 1.0)),
        Param("trim", "float", DEFAULT_TRIM, "pixels trimmed from each piece either side of a dangerous crossing", range=(0.01, None)),
    )
    outputs = (Output("markers", MARKERS, "the model markers, split and trimmed, under /Markers"),)

    def compute(self, ctx) -> None:
        (path,) = ctx.inputs["markers"]
        markers, periodic = read_marker_layer(path)
        markers = ghostbust(markers, periodic=periodic, st_tolerance=ctx.params["st_tolerance"], trim=ctx.params["trim"])
        write_marker_layer(ctx.output("markers"), markers, periodic)

