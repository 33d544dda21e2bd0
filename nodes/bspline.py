"""Endpoint-interpolating and periodic uniform cubic B-splines (paper §4.2).

Every marker curve in celtex is a uniform cubic B-spline over the parameter ``t`` in [0, 1]:

* open curves are *endpoint-interpolating*: the clamped uniform knot vector
  ``[0, 0, 0, 0, 1/S, 2/S, ..., 1, 1, 1, 1]`` over ``S = K - 3`` spans of ``K >= 4`` control
  points, so the curve starts at the first control point and ends at the last (the property
  that lets markers be linked "head to tail", §4.2);
* closed curves are *periodic*: ``K >= 3`` distinct control points on the uniform knots
  ``(i - 3) / K`` for ``i = 0 .. K + 6``, the first three control points repeated after the
  last, so the curve is C2 across ``t = 0 ≡ 1``.

These are exactly the knot vectors written to ``UsdGeom.NurbsCurves`` (order 4; see
``celtex.nodes.curves`` and schemas/files/markers.md). Evaluation uses scipy's
:class:`scipy.interpolate.BSpline`; the design ("basis") matrix, one row of four non-zero
basis values per parameter, is what the least-squares fit of ``celtex.nodes.fit`` solves with.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import BSpline

DEGREE = 3
ORDER = DEGREE + 1


def min_control_points(*, closed: bool) -> int:
    """The fewest control points a cubic needs: 4 for an open curve, 3 for a closed one."""
    return 3 if closed else 4


def _check_count(n_ctrl: int, closed: bool) -> None:
    if n_ctrl < min_control_points(closed=closed):
        kind = "closed (periodic)" if closed else "open"
        raise ValueError(
            f"an {kind} cubic B-spline needs at least {min_control_points(closed=closed)} control points, got {n_ctrl}"
        )


def knots(n_ctrl: int, *, closed: bool = False) -> np.ndarray:
    """The uniform knot vector of a cubic over ``n_ctrl`` control points, domain [0, 1].

    Open: clamped uniform, length ``n_ctrl + 4``. Closed: periodic uniform, length
    ``n_ctrl + 7``, for the ``n_ctrl + 3`` control points of :func:`extend_periodic`.
    """
    _check_count(n_ctrl, closed)
    if closed:
        return (np.arange(n_ctrl + 7, dtype=np.float64) - DEGREE) / n_ctrl
    spans = n_ctrl - DEGREE
    inner = np.arange(1, spans, dtype=np.float64) / spans
    return np.concatenate([np.zeros(ORDER), inner, np.ones(ORDER)])


def extend_periodic(ctrl: np.ndarray, *, shift=None) -> np.ndarray:
    """The ``K + 3`` control points of a closed curve: the first three repeated at the end.

    ``shift`` (broadcast to a row) is added to the repeated points. Geometry uses none; a
    parameter-space companion that winds once round a periodic direction uses its winding
    (e.g. ``(1, 0)`` for a silhouette that goes once round a sphere in u), so the curve is
    continuous in the lifted (unwrapped) parameter space.
    """
    ctrl = np.asarray(ctrl, dtype=np.float64)
    wrap = ctrl[:DEGREE]
    if shift is not None:
        wrap = wrap + np.asarray(shift, dtype=np.float64)
    return np.concatenate([ctrl, wrap], axis=0)


def _domain_parameters(t, closed: bool) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(t)):
        raise ValueError("curve parameters must be finite")
    if closed:
        # a closed curve's parameter is periodic; t = 1 stays 1 (the end of the lifted loop)
        outside = (t < 0.0) | (t > 1.0)
        return np.where(outside, np.mod(t, 1.0), t)
    if np.any((t < -1e-12) | (t > 1.0 + 1e-12)):
        raise ValueError(f"open-curve parameters must lie in [0, 1], got range [{t.min()}, {t.max()}]")
    return np.clip(t, 0.0, 1.0)


def design_matrix(t, n_ctrl: int, *, closed: bool = False) -> sp.csr_array:
    """The basis matrix ``B`` (M, K) with ``curve(t) = B @ ctrl``: four non-zeros a row.

    For a closed curve the columns of the three repeated control points are folded onto the
    first three, so ``B`` acts on the ``K`` distinct control points.
    """
    tt = _domain_parameters(t, closed)
    kv = knots(n_ctrl, closed=closed)
    full = BSpline.design_matrix(tt, kv, DEGREE).tocsr()
    if not closed:
        return sp.csr_array(full)
    fold = sp.vstack([sp.identity(n_ctrl, format="csr"), sp.identity(n_ctrl, format="csr")[:DEGREE]])
    return sp.csr_array(full @ fold)


def wrap_columns(t, n_ctrl: int) -> np.ndarray:
    """For a closed curve: the summed weight (M,) of the three repeated control points.

    ``curve(t) = B @ ctrl + wrap_columns(t) * shift`` for control points extended with a
    ``shift`` (:func:`extend_periodic`), which is how a winding companion is fitted.
    """
    tt = _domain_parameters(t, True)
    full = BSpline.design_matrix(tt, knots(n_ctrl, closed=True), DEGREE).tocsc()
    return np.asarray(full[:, n_ctrl:].sum(axis=1)).reshape(-1)


def evaluate(ctrl: np.ndarray, t, *, closed: bool = False, derivative: int = 0, shift=None) -> np.ndarray:
    """Points (M, D) (or their ``derivative``-th derivative in ``t``) of the spline over ``ctrl`` (K, D).

    ``shift`` is the winding of a closed parameter-space companion (:func:`extend_periodic`).
    """
    ctrl = np.asarray(ctrl, dtype=np.float64)
    if ctrl.ndim != 2:
        raise ValueError(f"control points must be an (K, D) array, got shape {ctrl.shape}")
    if derivative < 0:
        raise ValueError(f"derivative order must be >= 0, got {derivative}")
    n_ctrl = len(ctrl)
    _check_count(n_ctrl, closed)
    tt = _domain_parameters(t, closed)
    coeffs = extend_periodic(ctrl, shift=shift) if closed else ctrl
    spline = BSpline(knots(n_ctrl, closed=closed), coeffs, DEGREE, extrapolate=False)
    if derivative:
        spline = spline.derivative(derivative)
    return spline(tt)


def uniform_parameters(n: int, *, closed: bool = False) -> np.ndarray:
    """``n`` parameters evenly spaced in t: [0, 1] inclusive when open, [0, 1) when closed."""
    if n < 1:
        raise ValueError(f"need at least one sample, got {n}")
    if closed:
        return np.arange(n, dtype=np.float64) / n
    return np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)


def chord_length_parameters(points: np.ndarray, *, closed: bool = False) -> np.ndarray:
    """Chord-length parameters (N,) of a polyline (N, D) (§4.2), in [0, 1] (open) or [0, 1) (closed).

    The parameter of a point is the polyline length up to it over the total length (for a
    closed polyline the total includes the closing segment back to the first point).
    """
    pts = np.asarray(points, dtype=np.float64)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    total = seg.sum() + (np.linalg.norm(pts[0] - pts[-1]) if closed else 0.0)
    if not total > 0.0:
        raise ValueError("a curve of zero length has no chord-length parameterization")
    return np.concatenate([[0.0], np.cumsum(seg)]) / total
