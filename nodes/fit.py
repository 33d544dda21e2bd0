"""Least-squares fitting of marker curves with as few control points as an error allows (paper §4.2).

A chain of pixel corners from the silhouette detector (§4.1), or a traced pixel chain on the
drawing (§4.4), is approximated by a chord-length parameterized uniform cubic B-spline
(``celtex.nodes.bspline``): endpoint-interpolating when open, periodic when closed. For a
given number of control points ``K`` the control points minimise the squared distance
between the data and the curve at the data's parameters (an overdetermined linear system,
§4.2). The count is searched — grown geometrically until the largest deviation is within
``max_error`` pixels, then bisected back — so the marker uses as few control points as the
error threshold allows (:func:`fit_points`).

Details that make the fit hold on pixel data:

* The chord-length parameters are measured on the chain smoothed over a few points: the
  raw staircase of pixel corners is up to sqrt(2) times longer along diagonals than along
  the axes, which would make the parameterization, and the measured error, uneven.
* After each solve the parameters are corrected once by a Newton step towards the closest
  curve point (Hoschek's parameter correction), so the error measured is close to the
  geometric distance from a data point to the curve.
* An open fit interpolates the chain's end points exactly (markers link head to tail).
* A tiny second-difference penalty on the control polygon keeps the system well posed where
  spans hold no data (e.g. a two-point trace), without visibly biasing a fit.
* Companions (a model marker's ``st`` and ``P``) are fitted with the same basis matrix on
  the same parameters, so they are curves on the same parameter as the image curve;
  periodic parameter directions are unwrapped along the chain first (winding recorded as
  ``st_wrap``). They are smoothed along the chain first (they are sampled at pixel centres
  that zig-zag with the staircase), and the count must also hold *them* to the image curve:
  the surface point st(t) must lie where xy(t) is. Near a sphere's pole, where u turns
  fast along the limb, that takes several times the control points the image curve needs.
* A local kink never fails a whole marker. Where even the search's largest count leaves
  data points beyond ``max_error`` — an out-and-back spike of a few pixels, a corner too
  sharp for any smooth curve — those points (and a knot span round them) are left out and
  the rest is fitted again; each such place is returned as a :class:`Kink` (where it is,
  how far the curve passes from the data there), for the node to report. Only when such
  places would cover more than :data:`MAX_KINK_FRACTION` of the data is it a failure.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solveh_banded
from scipy.sparse.linalg import splu
from scipy.ndimage import gaussian_filter1d, uniform_filter1d
from scipy.spatial import cKDTree

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes import bspline
from celtex.nodes.curves import DRAWING, Chain, MarkerCurve
from celtex.nodes.kinds import CHAINS, MARKERS, TRACES
from celtex.nodes.markers_layer import (
    CHAINS_ROOT, TRACES_ROOT, read_chains, read_periodic, read_traces, write_marker_layer,
)
from celtex.nodes.node_io import open_layer_stage

#: Default largest deviation (pixels) between a pixel chain and its fitted curve. Pixel
#: corners of a boundary lie up to ~0.7 px from the true curve (the staircase), so a smooth
#: curve through their middle is ~0.7 px from some of them; 1 px leaves ~0.3 px for the
#: spline's own approximation error, which is about what the warp can tell apart.
DEFAULT_MAX_ERROR = 1.0

#: The companions' approximation error allowed, as a fraction of ``max_error`` (RMS along the curve).
COMPANION_ERROR_FRACTION = 0.15

#: Gaussian sigma, in chain points, of the smoothing of a chain's st and P before fitting.
COMPANION_SMOOTHING = 2.0

#: A fit may leave out kinks covering at most this share of its data points.
MAX_KINK_FRACTION = 0.1

_SMOOTHING_WINDOW = 5
_REGULARIZATION = 1e-6
_KINK_ROUNDS = 4


class FitError(ValueError):
    """The data cannot be fitted: too few distinct points, non-finite values, zero length, or
    too rough along too much of it. ``where`` is the image position (x, y) the failure is
    worst at, where there is one."""

    def __init__(self, message: str, where: tuple[float, float] | None = None):
        super().__init__(message)
        self.where = where


@dataclass(frozen=True)
class Kink:
    """A place where a fit left data points out: a kink no smooth curve follows within the bound.

    Attributes
    ----------
    where : image position (x, y) of the left-out data point farthest from the curve.
    deviation : its distance (px) from the fitted curve.
    points : (first, last) indices of the left-out data points, inclusive, in the order given
        (for a closed curve ``first > last`` when the run wraps round the start).
    """

    where: tuple[float, float]
    deviation: float
    points: tuple[int, int]

    def describe(self, max_error: float) -> str:
        """In a user's words, e.g. for a log line after the stroke's name."""
        x, y = self.where
        return (f"a kink near x={x:.0f}, y={y:.0f} is smoothed over: the curve passes {self.deviation:.1f} px "
                f"from the line there (max_error {max_error:g} px holds everywhere else)")


class _Unmet(Exception):
    """Internal: the search reached its largest count without meeting the bounds."""

    def __init__(self, fit: "SplineFit", n_ctrl: int):
        self.fit, self.n_ctrl = fit, n_ctrl


@dataclass(frozen=True)
class SplineFit:
    """The result of :func:`fit_points`.

    Attributes
    ----------
    ctrl : (K, 2) control points of the image curve.
    companions : the (K, D) control values of each companion, in the order given.
    t : the (corrected) parameters of the data points fitted (all but those of ``kinks``).
    max_error, rms_error : deviation (pixels) of the fitted data points from the curve at ``t``.
    companion_errors : per companion, its RMS change along the curve (pixels) when refitted
        with twice the control points: what this count fails to represent.
    closed : whether the spline is periodic.
    kinks : the places where data points were left out (:class:`Kink`); none for most data.
    """

    ctrl: np.ndarray
    companions: tuple[np.ndarray, ...]
    t: np.ndarray
    max_error: float
    rms_error: float
    companion_errors: tuple[float, ...]
    closed: bool
    kinks: tuple[Kink, ...] = ()


def _prepare(points, closed: bool) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise FitError(f"a curve to fit must be an (N, 2) array of pixel positions, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise FitError("the curve to fit contains NaN or infinite positions")
    if len(np.unique(pts, axis=0)) < 2:
        raise FitError(f"a curve needs at least 2 distinct points, got {len(np.unique(pts, axis=0))}")
    if closed and len(pts) < 3:
        raise FitError("a closed curve needs at least 3 points")
    return pts


def _initial_parameters(pts: np.ndarray, closed: bool) -> np.ndarray:
    if len(pts) > _SMOOTHING_WINDOW:
        smooth = uniform_filter1d(pts, _SMOOTHING_WINDOW, axis=0, mode="wrap" if closed else "nearest")
    else:
        smooth = pts
    try:
        return bspline.chord_length_parameters(smooth, closed=closed)
    except ValueError:  # smoothing collapsed a tiny loop: fall back to the raw points
        return bspline.chord_length_parameters(pts, closed=closed)


@lru_cache(maxsize=64)
def _roughness(n_ctrl: int, closed: bool) -> sp.csr_array:
    """D2^T D2 for the second-difference operator D2 of :func:`_second_differences` (sparse,
    five bands; kept for the counts the search tries again)."""
    d2 = _second_differences(n_ctrl, closed)
    return sp.csr_array(d2.T @ d2)


def _second_differences(n_ctrl: int, closed: bool) -> sp.csr_array:
    """The second-difference operator (sparse): (K, K) cyclic when closed, (K - 2, K) open."""
    eye = sp.identity(n_ctrl, format="csr")
    if closed:
        index = np.arange(n_ctrl)
        forward = sp.csr_array((np.ones(n_ctrl), (index, (index + 1) % n_ctrl)), shape=(n_ctrl, n_ctrl))
        return sp.csr_array(forward - 2 * eye + forward.T)
    return sp.csr_array(eye[2:] - 2 * eye[1:-1] + eye[:-2])


#: The normal matrix's half bandwidth: a cubic B-spline's design rows have four neighbouring
#: non-zeros (B^T B reaches three off the diagonal), D2^T D2 reaches two.
_BANDS = bspline.DEGREE
#: Up to this many control points the normal equations are solved dense: there a dense LU
#: (0.3-0.5 ms for 5 to 65 control points) costs less than sparse bookkeeping (0.7 ms at
#: 65); at 150 to 700 the band and sparse solves take 0.9-2.2 ms where dense LU took 1.5 to
#: 190 ms (measured on this machine, two curves' columns, four points per control point).
_DENSE_UP_TO = 100


def _solve(design, targets: np.ndarray, fixed: dict[int, np.ndarray], closed: bool) -> np.ndarray:
    """Control values (K, D) minimising |B c - targets|^2 + small * |D2 c|^2, with ``fixed`` rows held.

    The normal matrix is K x K and banded (:data:`_BANDS` either side), but for a closed
    curve's wrap-round corners. Up to :data:`_DENSE_UP_TO` control points it is solved
    dense (LU); above, where the free control points are one run of an open curve, as the
    symmetric positive definite band it is (Cholesky, O(K)), else (a closed curve) by
    sparse LU, whose fill-in the corners keep to a few columns.
    """
    n_rows, n_ctrl = design.shape
    gram = design.T @ design + _REGULARIZATION * max(n_rows / n_ctrl, 1.0) * _roughness(n_ctrl, closed)
    dense = n_ctrl <= _DENSE_UP_TO
    gram = gram.toarray() if dense else sp.csc_array(gram)
    rhs = np.asarray(design.T @ targets)
    ctrl = np.zeros((n_ctrl, targets.shape[1]))
    free = np.ones(n_ctrl, dtype=bool)
    for index, value in fixed.items():
        ctrl[index] = value
        free[index] = False
    run = np.flatnonzero(free)
    if len(run) < n_ctrl:
        rhs = rhs - gram[:, ~free] @ ctrl[~free]
    rhs = rhs[run]
    if dense:
        ctrl[run] = np.linalg.solve(gram[np.ix_(run, run)], rhs)
        return ctrl
    normal = gram[run][:, run]
    if not closed and run[-1] - run[0] == len(run) - 1:
        upper = np.zeros((_BANDS + 1, len(run)))
        for k in range(_BANDS + 1):
            upper[_BANDS - k, k:] = normal.diagonal(k)
        try:
            ctrl[run] = solveh_banded(upper, rhs)
            return ctrl
        except np.linalg.LinAlgError:  # not positive definite after all: LU says what it can
            pass
    ctrl[run] = splu(normal).solve(rhs)
    return ctrl


def _fit_count(pts: np.ndarray, t0: np.ndarray, n_ctrl: int, closed: bool):
    """Solve for ``n_ctrl`` control points, correct the parameters once, solve again."""
    t = t0
    fixed = {} if closed else {0: pts[0], n_ctrl - 1: pts[-1]}
    for correct in (True, False):
        design = bspline.design_matrix(t, n_ctrl, closed=closed)
        ctrl = _solve(design, pts, fixed, closed)
        if not correct:
            break
        residual = pts - design @ ctrl
        deriv = bspline.evaluate(ctrl, t, closed=closed, derivative=1)
        speed2 = np.maximum(np.einsum("ij,ij->i", deriv, deriv), 1e-12)
        t = t + np.einsum("ij,ij->i", residual, deriv) / speed2
        # clipped, not wrapped, on a closed curve too: a lifted companion (st winding round
        # a periodic direction) belongs to its point's lap of the loop
        t = np.clip(t, 0.0, 1.0)
        if not closed:
            t[0], t[-1] = 0.0, 1.0
    residual = np.linalg.norm(pts - design @ ctrl, axis=1)
    return ctrl, t, design, float(residual.max()), float(np.sqrt(np.mean(residual**2)))


def _fit_companions(design, t, n_ctrl, closed, comps, wraps) -> tuple[np.ndarray, ...]:
    fitted = []
    for values, wrap in zip(comps, wraps):
        targets = values
        if closed and wrap is not None:
            targets = values - np.outer(bspline.wrap_columns(t, n_ctrl), np.asarray(wrap, dtype=np.float64))
        fixed = {} if closed else {0: values[0], n_ctrl - 1: values[-1]}
        fitted.append(_solve(design, targets, fixed, closed))
    return tuple(fitted)


def _companion_refinement(ctrl_xy, t, closed, n_ctrl, values, wrap, fitted) -> float:
    """RMS change along the curve, in image pixels, of a companion refitted with twice the control points.

    A companion's data are sampled at pixel centres that zig-zag with the staircase, so its
    residual mostly measures that jitter. How much the fitted companion *moves* when the
    count is doubled (same parameters) measures what the count fails to represent. The
    change, projected on the companion's own tangent, is a parameter shift ``dt``; times the
    image curve's speed it is how many pixels along the marker the companion's surface point
    would move. Change across the companion's tangent is not counted: at a limb it is the
    depth direction, to which the image is blind.
    """
    shift = wrap if closed else None
    finer_count = 2 * n_ctrl
    design = bspline.design_matrix(t, finer_count, closed=closed)
    finer = _fit_companions(design, t, finer_count, closed, [values], [wrap])[0]
    coarse_values = bspline.evaluate(fitted, t, closed=closed, shift=shift)
    finer_values = bspline.evaluate(finer, t, closed=closed, shift=shift)
    speed = bspline.evaluate(finer, t, closed=closed, shift=shift, derivative=1)
    speed2 = np.einsum("ij,ij->i", speed, speed)
    # below the floor a companion does not move along t: relative to its typical speed, and
    # to its size, so that a constant companion (speed all rounding noise) shifts by nothing
    # rather than by noise over noise
    scale = max(float(np.abs(values).max()), 1.0)
    floor = max(1e-12 * float(np.median(speed2)), (1e-9 * scale) ** 2)
    dt = np.einsum("ij,ij->i", coarse_values - finer_values, speed) / np.maximum(speed2, floor)
    image_speed = np.linalg.norm(bspline.evaluate(ctrl_xy, t, closed=closed, derivative=1), axis=1)
    return float(np.sqrt(np.mean((dt * image_speed) ** 2)))


def _prepare_all(points, closed, companions):
    pts = _prepare(points, closed)
    comps = [np.asarray(c, dtype=np.float64) for c in companions]
    if closed and len(pts) > 3 and np.array_equal(pts[0], pts[-1]):
        pts, comps = pts[:-1], [c[:-1] for c in comps]
    for c in comps:
        if c.ndim != 2 or len(c) != len(pts) or not np.all(np.isfinite(c)):
            raise FitError(f"a companion must be a finite (N, D) array with N = {len(pts)}, got shape {c.shape}")
    return pts, comps


def _fit_all(pts, t0, n_ctrl, closed, comps, wraps) -> SplineFit:
    ctrl, t, design, err_max, err_rms = _fit_count(pts, t0, n_ctrl, closed)
    fitted = _fit_companions(design, t, n_ctrl, closed, comps, wraps)
    along = tuple(_companion_refinement(ctrl, t, closed, n_ctrl, v, w, c) for c, v, w in zip(fitted, comps, wraps))
    return SplineFit(ctrl=ctrl, companions=fitted, t=t, max_error=err_max, rms_error=err_rms,
                     companion_errors=along, closed=closed)


def fit_fixed(points, n_control: int, *, closed: bool = False, companions=(), companion_wraps=None) -> SplineFit:
    """Least-squares fit with exactly ``n_control`` control points (see :func:`fit_points`)."""
    pts, comps = _prepare_all(points, closed, companions)
    if n_control < bspline.min_control_points(closed=closed):
        raise ValueError(f"need at least {bspline.min_control_points(closed=closed)} control points, got {n_control}")
    wraps = list(companion_wraps) if companion_wraps is not None else [None] * len(comps)
    return _fit_all(pts, _initial_parameters(pts, closed), n_control, closed, comps, wraps)


def fit_points(
    points,
    *,
    closed: bool = False,
    max_error: float = DEFAULT_MAX_ERROR,
    companions=(),
    companion_wraps=None,
    max_control_points: int | None = None,
    relax_kinks: bool = True,
) -> SplineFit:
    """Fit a uniform cubic B-spline to an (N, 2) pixel chain with as few control points as possible.

    The count is the smallest found (growing by half, then bisecting) for which the image
    curve is within ``max_error`` px of every data point *and* each companion moves by at
    most ``COMPANION_ERROR_FRACTION * max_error`` px RMS along the curve when refitted with
    twice the control points (:attr:`SplineFit.companion_errors`). A model marker's surface points must
    follow the image curve too, and on a sphere's limb near a pole, where u turns fast,
    they need several times more control points than the image curve does. Where the image
    curve holds but a companion's error stops falling (by 10 %) as the count grows, the
    companion has reached the noise of its pixel samples, and the previous count is taken.

    Where even ``max_control_points`` leave data points beyond ``max_error`` (a kink: an
    out-and-back spike, a corner too sharp for a smooth curve), those points and a knot span
    either side are left out and the rest is fitted again, up to a few rounds; the places
    are :attr:`SplineFit.kinks`. The relaxation is local: every other point still holds.

    Parameters
    ----------
    points : (N, 2) image-space points in walking order (a closed chain without its first
        point repeated at the end; a repeated one is dropped).
    closed : fit a periodic spline.
    max_error : the largest allowed deviation in pixels of a data point from the curve.
    companions : (N, D) arrays fitted on the same parameters (e.g. lifted ``st``, ``P``).
    companion_wraps : for a closed fit, per companion the (D,) growth over one loop (the
        winding of a lifted periodic parameter), or None for none.
    max_control_points : the search limit (default: half the number of points, at least
        the minimum).
    relax_kinks : leave kinks out as above; False: :class:`FitError` instead.

    Raises
    ------
    FitError
        Bad data, or bounds that cannot be met: kinks over more than
        :data:`MAX_KINK_FRACTION` of the points, or companions that no count holds.
    """
    if not max_error > 0:
        raise ValueError(f"max_error must be a positive number of pixels, got {max_error}")
    pts, comps = _prepare_all(points, closed, companions)
    wraps = list(companion_wraps) if companion_wraps is not None else [None] * len(comps)
    left_out = np.zeros(len(pts), dtype=bool)
    for _ in range(_KINK_ROUNDS + 1):
        kept = np.nonzero(~left_out)[0]
        k_max = max(bspline.min_control_points(closed=closed), max_control_points or len(kept) // 2)
        try:
            fit = _search(pts[kept], [c[kept] for c in comps], wraps, closed, max_error, k_max)
        except _Unmet as miss:
            unmet = miss
            over = _beyond(unmet.fit, pts[kept], closed, max_error)
            if not relax_kinks or not over.any():
                raise _unmet_error(unmet, pts[kept], closed, max_error) from None
            span = max(2, int(np.ceil(len(kept) / unmet.n_ctrl)))
            widened = _widen(over, span, closed)
            left_out[kept[widened]] = True
            if left_out.sum() > MAX_KINK_FRACTION * len(pts) or len(pts) - left_out.sum() < 4:
                where = _worst_place(unmet.fit, pts[kept], closed)
                raise FitError(
                    f"cannot fit a curve within {max_error:g} px: it stays up to "
                    f"{unmet.fit.max_error:.1f} px away along more than {MAX_KINK_FRACTION:.0%} of them, e.g. near "
                    f"x={where[0]:.0f}, y={where[1]:.0f} (too rough to fit; raise max_error)", where) from None
            continue
        if not left_out.any():
            return fit
        return replace(fit, kinks=_kinks(fit, pts, left_out, closed))
    where = _worst_place(unmet.fit, pts[kept], closed)
    raise FitError(f"cannot fit a curve within {max_error:g} px even leaving out the kinks "
                   f"found in {_KINK_ROUNDS} rounds, e.g. near x={where[0]:.0f}, y={where[1]:.0f}; raise max_error",
                   where)


def _search(pts, comps, wraps, closed, max_error, k_max) -> SplineFit:
    """The fewest control points meeting the bounds (see :func:`fit_points`), or :class:`_Unmet`."""
    t0 = _initial_parameters(pts, closed)
    k_min = bspline.min_control_points(closed=closed)
    results: dict[int, SplineFit] = {}
    def meets(k: int) -> bool:
        if k not in results:
            results[k] = _fit_all(pts, t0, k, closed, comps, wraps)
        fit = results[k]
        return fit.max_error <= max_error and all(
            e <= max_error * COMPANION_ERROR_FRACTION for e in fit.companion_errors)

    # grow geometrically until the bounds hold, then bisect between the last miss and the hit.
    # If the image curve holds but a companion's error stops falling as the count grows, the
    # companion has reached its data's noise (finer fits start following the jitter): the
    # previous count is taken as the hit.
    low, k = k_min - 1, k_min
    while not meets(k):
        previous = results.get(low)
        fit = results[k]
        if (previous is not None and previous.max_error <= max_error and fit.max_error <= max_error
                and all(e > 0.9 * p for e, p in zip(fit.companion_errors, previous.companion_errors))):
            k = low
            low = max((c for c in results if c < k), default=k_min - 1)
            break
        if k >= k_max:
            raise _Unmet(fit, k)
        low, k = k, min(k_max, max(k + 1, int(np.ceil(k * 1.5))))
    high = k
    while high - low > 1:
        mid = (low + high) // 2
        if meets(mid):
            high = mid
        else:
            low = mid
    return results[high]


def _residuals(fit: SplineFit, pts: np.ndarray) -> np.ndarray:
    return np.linalg.norm(pts - bspline.evaluate(fit.ctrl, fit.t, closed=fit.closed), axis=1)


def _beyond(fit: SplineFit, pts: np.ndarray, closed: bool, max_error: float) -> np.ndarray:
    return _residuals(fit, pts) > max_error


def _widen(mask: np.ndarray, span: int, closed: bool) -> np.ndarray:
    """``mask`` grown by ``span`` points either way along the chain (round the loop when closed)."""
    kernel = np.ones(2 * span + 1)
    if closed:
        padded = np.concatenate([mask[-span:], mask, mask[:span]]).astype(float)
        return np.convolve(padded, kernel, mode="same")[span:span + len(mask)] > 0
    return np.convolve(mask.astype(float), kernel, mode="same") > 0


def _worst_place(fit: SplineFit, pts: np.ndarray, closed: bool) -> tuple[float, float]:
    x, y = pts[int(np.argmax(_residuals(fit, pts)))]
    return float(x), float(y)


def _unmet_error(unmet: _Unmet, pts: np.ndarray, closed: bool, max_error: float) -> FitError:
    """The search's failure in a user's words, with the place it is worst at."""
    fit = unmet.fit
    if fit.max_error > max_error:
        where = _worst_place(fit, pts, closed)
        return FitError(
            f"cannot fit a curve within {max_error:g} px even with {unmet.n_ctrl} control points: "
            f"it stays {fit.max_error:.2f} px away near x={where[0]:.0f}, y={where[1]:.0f}", where)
    worst = int(np.argmax(fit.companion_errors))
    name = ("surface coordinates (st)", "surface points (P)")[worst] if len(fit.companion_errors) == 2 else \
        f"companion {worst}"
    return FitError(
        f"cannot fit the model's {name} along the marker with {unmet.n_ctrl} control points "
        f"(they still move {fit.companion_errors[worst]:.2f} px along it, "
        f"{COMPANION_ERROR_FRACTION * max_error:.2f} px allowed); raise max_error")


def _kinks(fit: SplineFit, pts: np.ndarray, left_out: np.ndarray, closed: bool) -> tuple[Kink, ...]:
    """The runs of left-out points, each with its worst point's distance from the curve."""
    dense = bspline.evaluate(fit.ctrl, np.linspace(0.0, 1.0, max(2000, 8 * len(pts))), closed=closed)
    distance = cKDTree(dense).query(pts)[0]
    idx = np.nonzero(left_out)[0]
    runs = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1)
    if closed and len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == len(pts) - 1:
        runs = [np.concatenate([runs[-1], runs[0]])] + runs[1:-1]
    kinks = []
    for run in runs:
        worst = run[int(np.argmax(distance[run]))]
        kinks.append(Kink(where=(float(pts[worst, 0]), float(pts[worst, 1])), deviation=float(distance[worst]),
                          points=(int(run[0]), int(run[-1]))))
    return tuple(kinks)


def unwrap_periodic(st: np.ndarray, periodic: tuple[bool, bool], *, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Unwrap the periodic directions of an (N, 2) ``st`` chain; return (lifted st, winding (2,)).

    Each step along the chain is taken modulo 1 into [-0.5, 0.5) on a periodic direction, so
    a chain crossing the seam u = 0 ≡ 1 stays continuous. For a closed chain the winding is
    the whole number of times it goes round (steps summed over the loop, closing step included).
    """
    st = np.asarray(st, dtype=np.float64)
    lifted = st.copy()
    winding = np.zeros(2)
    for axis in (0, 1):
        if not periodic[axis]:
            continue
        steps = np.diff(st[:, axis])
        steps = steps - np.round(steps)
        lifted[:, axis] = st[0, axis] + np.concatenate([[0.0], np.cumsum(steps)])
        if closed:
            close = st[0, axis] - st[-1, axis]
            winding[axis] = np.round(steps.sum() + close - np.round(close))
    return lifted, winding


def _smooth_along_chain(values: np.ndarray, *, closed: bool, winding=None) -> np.ndarray:
    """Gaussian smoothing along a chain without pulling its ends.

    A closed chain wraps round (its winding drift removed first). An open one is padded by
    point reflection about each end (``2 x0 - x_k``), which a straight run continues
    exactly, so the smoothed ends stay where the data end.
    """
    n = len(values)
    if n < 5:
        return values
    if closed:
        drift = np.outer(np.arange(n) / n, winding) if winding is not None else 0.0
        return gaussian_filter1d(values - drift, COMPANION_SMOOTHING, axis=0, mode="wrap") + drift
    pad = min(n - 1, int(np.ceil(4 * COMPANION_SMOOTHING)))
    head = 2 * values[0] - values[pad:0:-1]
    tail = 2 * values[-1] - values[-2 : -pad - 2 : -1]
    padded = np.concatenate([head, values, tail])
    return gaussian_filter1d(padded, COMPANION_SMOOTHING, axis=0, mode="nearest")[pad : pad + n]


def fit_chain(
    chain: Chain,
    *,
    max_error: float = DEFAULT_MAX_ERROR,
    periodic: tuple[bool, bool] = (False, False),
    on_kink: Callable[[Kink], None] | None = None,
) -> MarkerCurve:
    """Fit a silhouette/border chain (§4.1) as a model marker, with its ``st`` and ``P`` companions.

    ``periodic`` says which of the model's parameter directions (u, v) are periodic; those
    are unwrapped along the chain so that a marker crossing the seam stays continuous.
    The companions are first smoothed along the chain (a Gaussian of
    :data:`COMPANION_SMOOTHING` points): they are sampled at pixel centres that zig-zag
    with the staircase, and near a limb or a pole that jitter is large in parameter space.
    ``on_kink`` is called with each :class:`Kink` the fit left out.
    """
    lifted, winding = unwrap_periodic(chain.st, periodic, closed=chain.closed)
    st = _smooth_along_chain(lifted, closed=chain.closed, winding=winding)
    P = _smooth_along_chain(chain.P, closed=chain.closed)
    fit = fit_points(
        chain.xy, closed=chain.closed, max_error=max_error,
        companions=(st, P), companion_wraps=(winding, None),
    )
    _report(fit, on_kink)
    st_ctrl, p_ctrl = fit.companions
    return MarkerCurve(
        label=chain.label, closed=chain.closed, xy=fit.ctrl, st=st_ctrl, P=p_ctrl,
        texture_id=chain.texture_id, st_wrap=winding if chain.closed else np.zeros(2),
    )


def fit_trace(
    points, *, closed: bool = False, max_error: float = DEFAULT_MAX_ERROR, label: str = DRAWING,
    on_kink: Callable[[Kink], None] | None = None,
) -> MarkerCurve:
    """Fit a traced pixel chain (N, 2) on the drawing (§4.4) as a drawing marker (no st/P).
    ``on_kink`` is called with each :class:`Kink` the fit left out."""
    fit = fit_points(points, closed=closed, max_error=max_error)
    _report(fit, on_kink)
    return MarkerCurve(label=label, closed=closed, xy=fit.ctrl)


def _report(fit: SplineFit, on_kink: Callable[[Kink], None] | None) -> None:
    if on_kink is not None:
        for kink in fit.kinks:
            on_kink(kink)


class FitNode(NodeType):
    """Chains of pixels become marker curves (§4.2): model chains and drawing traces alike."""

    name = "fit"
    version = 2  # 2: kinks left out and reported instead of failing the frame
    doc = "Fit silhouette/border chains or traced strokes with as few B-spline control points as max_error allows (§4.2)."
    inputs = (Input("chains", (CHAINS, TRACES), "silhouette chains (from silhouette) or traced strokes (from trace)"),)
    params = (
        Param("max_error", "float", DEFAULT_MAX_ERROR, "largest distance (px) of a chain point from its curve", range=(0.01, None)),
        Param("min_points", "int", 12, "chains with fewer points (aliasing specks) are dropped", range=(2, None)),
    )
    outputs = (Output("markers", MARKERS, "order-4 NurbsCurves under /Markers (schemas/files/markers.md)"),)

    def compute(self, ctx) -> None:
        (path,) = ctx.inputs["chains"]
        source = open_layer_stage(path)
        max_error, min_points = ctx.params["max_error"], ctx.params["min_points"]
        periodic = (False, False)
        markers = []
        if source.GetPrimAtPath(TRACES_ROOT):
            for name, (xy, closed) in read_traces(source).items():
                try:
                    markers.append(fit_trace(xy, closed=closed, max_error=max_error, label=name,
                                             on_kink=lambda kink, s=name: _warn_kink(ctx, s, kink, max_error)))
                except FitError as exc:
                    raise BadInput(f"cannot fit the trace of stroke {name!r}: {exc}", file=str(path)) from None
        else:
            periodic = read_periodic(source.GetPrimAtPath(CHAINS_ROOT))
            for chain in read_chains(source, CHAINS_ROOT):
                if len(chain.xy) < min_points:
                    ctx.log(f"dropped a {chain.label} chain of {len(chain.xy)} points (min_points {min_points})")
                    continue
                x, y = chain.xy.mean(axis=0)
                try:
                    markers.append(fit_chain(chain, max_error=max_error, periodic=periodic,
                                             on_kink=lambda kink, s=chain.label: _warn_kink(ctx, s, kink, max_error)))
                except FitError as exc:
                    raise BadInput(f"cannot fit the {chain.label} chain around x={x:.0f}, y={y:.0f}: {exc}",
                                   file=str(path)) from None
        write_marker_layer(ctx.output("markers"), markers, periodic)


def _warn_kink(ctx, subject: str, kink: Kink, max_error: float) -> None:
    """Tell the user where a fit smoothed over a kink (DESIGN.md: shown with node, frame, place):
    ``subject`` is the stroke's name, or the model marker's label."""
    ctx.warn(kink.describe(max_error), where=kink.where, subject=subject)
