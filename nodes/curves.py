"""Marker data: raw silhouette/border chains and fitted marker curves.

* :class:`Chain` — one connected run of classified pixel boundaries from the uv-image
  (paper §4.1): image-space points at pixel corners, and per point the parameter-space
  ``(u, v)`` and 3-D surface point ``P`` of the closer pixel. Stored as a linear
  ``UsdGeom.BasisCurves``.
* :class:`MarkerCurve` — a fitted marker (§4.2): a uniform cubic B-spline
  (``celtex.nodes.bspline``) in image space, and for a model marker its ``st`` and ``P``
  companions on the same parameter. Stored exactly as an order-4 ``UsdGeom.NurbsCurves``.

Both hold numpy arrays, so they compare by identity (``eq=False``); compare their arrays or
evaluations instead. Their USD form is read and written by ``celtex.nodes.markers_layer``, and
written down in schemas/files/markers.md. Control values are held at
float32 precision, the precision of USD's ``point3f``/``texCoord2f``, so that the curve in
memory is the curve in the file (DESIGN.md: the file says precisely the curve the warp uses).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from celtex.nodes import bspline

SILHOUETTE = "silhouette"
BORDER_LABELS = ("border:u0", "border:u1", "border:v0", "border:v1")
MODEL_LABELS = (SILHOUETTE, *BORDER_LABELS)
DRAWING = "drawing"


def _array(name: str, value, width: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must be an (N, {width}) array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return arr


@dataclass(frozen=True, eq=False)
class Chain:
    """A chain of pixel boundaries of one type and colour (paper §4.1).

    Attributes
    ----------
    label : one of :data:`MODEL_LABELS`.
    closed : whether the last point joins the first (the joining segment is implied).
    xy : (N, 2) pixel corners in image space (x right, y down), in walking order; the closer
        pixel lies on the left of the walking direction as seen on screen.
    st : (N, 2) ``(u, v)`` of the closer pixel at each point (periodic directions wrapped to [0, 1)).
    P : (N, 3) world-space surface point seen at the centre of that closer pixel.
    texture_id : the model/texture id of the closer pixels (>= 1).
    """

    label: str
    closed: bool
    xy: np.ndarray
    st: np.ndarray
    P: np.ndarray
    texture_id: int

    def __post_init__(self):
        if self.label not in MODEL_LABELS:
            raise ValueError(f"chain label must be one of {MODEL_LABELS}, got {self.label!r}")
        xy, st, P = _array("xy", self.xy, 2), _array("st", self.st, 2), _array("P", self.P, 3)
        if not len(xy) == len(st) == len(P):
            raise ValueError(f"xy, st and P must have one row per point, got {len(xy)}, {len(st)}, {len(P)}")
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "st", st)
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "texture_id", int(self.texture_id))


@dataclass(frozen=True, eq=False)
class MarkerCurve:
    """A marker curve: a chord-length parameterized uniform cubic B-spline (paper §4.2).

    Attributes
    ----------
    label : a model label (:data:`MODEL_LABELS`) or, for a drawing marker, any name (``"drawing"``).
    closed : periodic (closed) or endpoint-interpolating (open) spline.
    xy : (K, 2) image-space control points (K >= 4 open, K >= 3 closed).
    st : (K, 2) parameter-space control values on the same parameter, or None (drawing marker).
        Lifted: a periodic direction is unwrapped along the curve, so values may leave
        [0, 1]; take them modulo 1 on the surface's periodic directions.
    P : (K, 3) world-space control values on the same parameter, or None.
    texture_id : the model/texture id (0 for a drawing marker).
    st_wrap : (2,) how much the lifted ``st`` grows over one loop of a closed curve
        (e.g. ``(1, 0)`` for a silhouette going once round a sphere's periodic u); zeros otherwise.
    """

    label: str
    closed: bool
    xy: np.ndarray
    st: np.ndarray | None = None
    P: np.ndarray | None = None
    texture_id: int = 0
    st_wrap: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self):
        if not isinstance(self.label, str) or not self.label:
            raise ValueError(f"marker label must be a non-empty string, got {self.label!r}")
        closed = bool(self.closed)
        xy = _float32(_array("xy control points", self.xy, 2))
        if len(xy) < bspline.min_control_points(closed=closed):
            raise ValueError(
                f"a {'closed' if closed else 'open'} marker needs at least "
                f"{bspline.min_control_points(closed=closed)} control points, got {len(xy)}"
            )
        st = None if self.st is None else _float32(_array("st control values", self.st, 2))
        P = None if self.P is None else _float32(_array("P control values", self.P, 3))
        for name, arr in (("st", st), ("P", P)):
            if arr is not None and len(arr) != len(xy):
                raise ValueError(f"{name} must have one row per control point ({len(xy)}), got {len(arr)}")
        wrap = np.asarray(self.st_wrap, dtype=np.float64).reshape(-1)
        if wrap.shape != (2,) or not np.all(np.isfinite(wrap)) or np.any(wrap != np.round(wrap)):
            raise ValueError(f"st_wrap must be two whole numbers (windings), got {self.st_wrap!r}")
        if not closed and np.any(wrap != 0):
            raise ValueError("only a closed marker can wind round a periodic direction (st_wrap must be 0)")
        for name, value in (("closed", closed), ("xy", xy), ("st", st), ("P", P), ("st_wrap", wrap)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "texture_id", int(self.texture_id))

    @property
    def n_control(self) -> int:
        return len(self.xy)

    @property
    def is_model_marker(self) -> bool:
        return self.st is not None

    def evaluate(self, t) -> np.ndarray:
        """Image-space points (M, 2) at parameters ``t`` (M,) in [0, 1]."""
        return bspline.evaluate(self.xy, t, closed=self.closed)

    def tangent(self, t) -> np.ndarray:
        """Image-space derivative d(xy)/dt (M, 2): the (unnormalized) tangent."""
        return bspline.evaluate(self.xy, t, closed=self.closed, derivative=1)

    def evaluate_st(self, t) -> np.ndarray:
        """Lifted parameter-space points (M, 2) at ``t`` (see ``st``)."""
        if self.st is None:
            raise ValueError(f"marker {self.label!r} has no st companion (a drawing marker)")
        return bspline.evaluate(self.st, t, closed=self.closed, shift=self.st_wrap if self.closed else None)

    def evaluate_P(self, t) -> np.ndarray:
        """World-space surface points (M, 3) at ``t``."""
        if self.P is None:
            raise ValueError(f"marker {self.label!r} has no P companion")
        return bspline.evaluate(self.P, t, closed=self.closed)

    def sample(self, n: int) -> np.ndarray:
        """``n`` image-space points uniformly in t ([0, 1] open, [0, 1) closed)."""
        return self.evaluate(bspline.uniform_parameters(n, closed=self.closed))

    def length(self, n: int = 256) -> float:
        """Image-space arc length (pixels), from ``n`` uniform samples (closing segment included)."""
        xy = self.evaluate(np.linspace(0.0, 1.0, n))
        return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def _float32(arr: np.ndarray) -> np.ndarray:
    return arr.astype(np.float32).astype(np.float64)
