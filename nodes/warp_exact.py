"""The warp made exact at the markers: a second stage after eqs. (1)–(4) (paper §5, §6.3).

Eq. (4) is a weighted average of every marker sample's tentative point, so a model marker is
pulled towards its drawing marker but not onto it: the other samples of its own curve and
every other pair (§6.3's extra markers and marker points) have a say there too (on the
carpet shot, eq. (4) leaves samples up to 12 px from their drawing samples). §5 asks that
"each warped model marker lies on its associated drawing marker"; this stage makes it so and
keeps eq. (4), untouched, as the first stage.

Let q₄ be the warp of eq. (4) and r_k = D_k − q₄(M_k) its residual at marker sample k (every
sample t of every pair, and every marker point). The warp is q = q₄ + δ, with

    δ(P) = Σ_k a_k(P) r_k / (1 + Σ_k a_k(P)),   a_k(P) = λ_k φ(d_k(P) / ρ),

    φ(s) = (1 / s² − 1)²  for s < 1,  0 beyond,

where d_k(P) is the warp's own distance d (§5.1: world space on the reference mesh, along its
surface, or on screen) from the point P under p to the point P_k under sample k, ρ the
stage's radius (``radius`` times the warp's reference length, like ε), and λ_k the length of
model marker that sample k stands for, over ρ (1 for a marker point), so that Σ_k a_k is a
line integral along the markers whatever their sample count. It is a transfinite
inverse-distance (Shepard) interpolant with a compact weight and a background weight of 1
for "no correction":

- **exact**: a_k grows as 1/d⁴ towards P_k, so δ(P_k) = r_k and q(M_k) = D_k: every sample of
  every drawing marker, extra marker and marker point is hit (to rounding) however many pairs
  there are (samples that coincide share their mean residual);
- **bounded**: δ is a convex combination of the residuals and of 0, so no vertex moves by
  more than the largest residual: the stage adds no displacement of its own and cannot
  overshoot between markers;
- **local**: δ = 0 farther than ρ from every sample, where no marker pulls, and it fades to 0
  smoothly (φ and φ′ vanish at s = 1: C¹ there, smooth elsewhere off the samples; flat
  across a marker, so it does not tilt the surface where it meets a silhouette);
- **3-D**: the weights use the warp's d, so the stage keeps to the side of a fold that the
  warp keeps to (Figure 6); depth is untouched (the node unprojects at the original depth).

Chosen by measurement (``bench/bench_warp_exact.py`` on the test scenes and
``bench/bench_warp_exact_shots.py`` on the sample shots print the figures) over the
candidates issue 13 named, and one more:

- a Wendland C² radial basis function and scipy's thin-plate spline (``RBFInterpolator``),
  solved to interpolate the residuals. They hit the samples too, but need a dense K × K solve
  a frame (K = every marker sample, one to three thousand: the whole warp of the bent carpet
  takes 0.8–1.6 s with the Wendland RBF, 0.1–0.45 s with this stage, 0.07–0.13 s for eq. (4)
  alone, on one loaded core), are singular where two markers share a point (a carpet's borders meet at its
  corners, a silhouette ends on a border) unless such samples are merged first, stray
  between dense samples (the Wendland RBF 0.43 px off the bent carpet's markers between
  samples, against 0.05–0.07 px here) and do not decay (the thin-plate spline moves the
  squashed ball's far side by 186 px and turns 343 triangles over);
- the same weights blending in each sample's own eq. (1) (its coordinate frame) instead of a
  constant residual. Near a silhouette that makes the warp a function of the screen point
  alone, so the warped silhouette stays the outline even where extra markers make eq. (4)
  push the surface in front of it outwards (the squashed ball with three extra markers:
  outline 0.26 px off the drawing, against 2.0 px here and 3.45 px for eq. (4)); but a
  frame's rigid extrapolation drifts from eq. (4) by pixels a few dozen pixels away, and
  where two markers' frames disagree (a silhouette ending on a border) it turns triangles
  over that eq. (4) keeps (on the carpet shot, 28 front-facing triangles on one frame where
  eq. (4) turns none; on the ball shot with one extra marker, 55 against 2).

ρ = 0.25 by default: the rendered outline and the flips are best there of 0.05, 0.1, 0.25
and 0.5 (the ball with three extra markers: outline 2.73, 2.54, 2.02, 2.00 px; triangles
turned over 220, 274, 214, 210, against eq. (4)'s 200).

What this stage does not do: eq. (4) with extra markers on a squashed shape pushes the
front of the surface beside a silhouette outwards (a marker's frame is rigid, the squash is
not), and δ, exact on the silhouette and flat across it, leaves that in place, so the
rendered outline can still stand off a drawn silhouette that every marker sample meets (the
ball shot with three extra markers: 0.69 px mean, against 1.07 px for eq. (4) alone and 0.15
px without them).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

#: Points per chunk of the pruned evaluation: small enough that a chunk's bounding box is
#: small against ρ (so few samples are near it), large enough to amortise the per-chunk work.
CHUNK_POINTS = 256


def marker_lengths(markers: Sequence, *, screen: bool = False) -> np.ndarray:
    """The length of model marker each sample stands for (K,), in the warp's order.

    A curve sample stands for half of each segment beside it (the segments of a closed curve
    wrap round), measured between the 3-D points under the samples (``model_P``), or between
    their screen points (``model_xy``) for the screen distance; a marker point (one
    coordinate system, §6.3) stands for NaN: it is weighted as one point, not a length.
    """
    lengths = []
    for marker in markers:
        points = np.atleast_2d(np.asarray(marker.model_xy if screen else marker.model_P, dtype=np.float64))
        if len(points) == 1:
            lengths.append(np.array([np.nan]))
            continue
        segments = np.linalg.norm(np.diff(points, axis=0), axis=1)
        if getattr(marker, "closed", False):
            segments = np.append(segments, np.linalg.norm(points[0] - points[-1]))
            lengths.append(0.5 * (segments + np.roll(segments, 1)))
        else:
            share = np.zeros(len(points))
            share[:-1] += 0.5 * segments
            share[1:] += 0.5 * segments
            lengths.append(share)
    return np.concatenate(lengths)


def _field(scaled_d2: np.ndarray, weighted: np.ndarray) -> np.ndarray:
    """δ at points whose squared distances to the samples, over ρ², are ``scaled_d2`` (n, k),
    float32, overwritten; ``weighted`` (k, 3) = [λ r, λ]. A distance within 1e-6 ρ of a sample
    counts as 1e-6 ρ: there φ is 10²⁴, so that sample (with any that coincide) decides δ to
    float32 rounding (about 1e-7 of its residual) and nothing overflows."""
    a = np.clip(scaled_d2, np.float32(_ON_SAMPLE), np.float32(1.0), out=scaled_d2)  # s², at most 1: φ = 0 beyond
    np.reciprocal(a, out=a)
    np.subtract(a, np.float32(1.0), out=a)
    np.square(a, out=a)                                                   # φ(d / ρ)
    sums = (a @ weighted).astype(np.float64)                              # Σ λ φ r, Σ λ φ
    return sums[:, :2] / (1.0 + sums[:, 2:])


#: The squared distance (over ρ²) below which a point is on a sample (see :func:`_field`).
_ON_SAMPLE = 1e-12


def _scaled_d2(points: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """Squared distances (n, k) float32 between two sets near each other: one matrix product
    [a, |a|², 1] · [-2b, 1, |b|²]ᵀ of the float32 coordinates centred on the points' mean
    (the sets lie within a few ρ of it, so rounding costs about 1e-7 of ρ²), and the pairs
    closer than 0.01 ρ, where one sample's weight comes to dominate, again in float64, so
    that a point on a sample is there to 1e-12 of ρ² and is hit (tests/test_warp_exact.py)."""
    centre = points.mean(axis=0)
    a, b = (points - centre).astype(np.float32), (sources - centre).astype(np.float32)
    left = np.column_stack([a, np.einsum("nd,nd->n", a, a), np.ones(len(a), np.float32)])
    right = np.column_stack([-2.0 * b, np.ones(len(b), np.float32), np.einsum("kd,kd->k", b, b)])
    d2 = left @ right.T
    rows, cols = np.nonzero(d2 < _NEAR)
    d2[rows, cols] = np.einsum("nd,nd->n", points[rows] - sources[cols], points[rows] - sources[cols])
    return d2


#: Squared distance (over ρ²) within which :func:`_scaled_d2` measures again in float64.
_NEAR = 1e-4


def residual_field(points, sources, residuals, lengths, *, radius: float, distances=None) -> np.ndarray:
    """δ (N, 2) at ``points``: the ``residuals`` (K, 2) at ``sources`` interpolated.

    ``points`` (N, D) and ``sources`` (K, D) are in units of the reference length (world
    points, or screen points for the screen distance), ``lengths`` (K,) from
    :func:`marker_lengths` in the same units, ``radius`` ρ > 0. With ``distances`` (K, N),
    the distances along the surface (inf where a sample does not reach a point), those are
    used, densely, instead of the Euclidean distances between points and sources.
    """
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"exact_radius must be positive, got {radius}")
    residuals = np.asarray(residuals, dtype=np.float64)
    lengths = np.asarray(lengths, dtype=np.float64)
    if residuals.shape != (len(lengths), 2) or not np.all(np.isfinite(residuals)):
        raise ValueError(f"residuals must be finite, of shape ({len(lengths)}, 2), got {residuals.shape}")
    weights = np.where(np.isnan(lengths), 1.0, lengths / radius)
    weighted = (np.column_stack([residuals, np.ones(len(weights))]) * weights[:, None]).astype(np.float32)
    if distances is not None:
        distances = np.asarray(distances)
        delta = np.empty((distances.shape[1], 2))
        for start in range(0, len(delta), CHUNK_POINTS):
            rows = slice(start, start + CHUNK_POINTS)
            block = np.square(distances[:, rows].T / radius, dtype=np.float32)
            delta[rows] = _field(np.nan_to_num(block, nan=np.inf), weighted)
        return delta
    points = np.asarray(points, dtype=np.float64) / radius
    sources = np.asarray(sources, dtype=np.float64) / radius
    delta = np.zeros((len(points), 2))
    if len(points) == 0:
        return delta
    # chunks of points close together (a k-d tree's leaf order), each against only the
    # samples within ρ of its bounding box: exact, and most of the N x K pairs are skipped
    order = cKDTree(points, leafsize=CHUNK_POINTS // 2, balanced_tree=False).indices
    for start in range(0, len(order), CHUNK_POINTS):
        rows = order[start:start + CHUNK_POINTS]
        chunk = points[rows]
        gap = np.maximum(chunk.min(axis=0) - sources, 0.0) + np.maximum(sources - chunk.max(axis=0), 0.0)
        near = np.flatnonzero(np.einsum("kd,kd->k", gap, gap) < 1.0)
        if len(near):
            delta[rows] = _field(_scaled_d2(chunk, sources[near]), weighted[near])
    return delta


def exact_correction(points, markers: Sequence, sources, residuals, *, radius: float, length: float,
                     screen: bool = False, distances=None) -> np.ndarray:
    """The second stage at the warp's points: δ (N, 2), so that q₄ + δ hits every marker sample.

    Parameters
    ----------
    points : (N, D)
        The points P under the vertices: world space (D = 3) or, with ``screen``, their
        screen points.
    markers : sequence
        The warp's pairs and marker points, in its order (for the lengths λ).
    sources : (K, D)
        The points P_k under their samples, as ``points``.
    residuals : (K, 2)
        r_k = D_k - q₄(M_k), image pixels.
    radius : float
        ρ relative to ``length``, > 0: δ = 0 farther than ρ from every sample.
    length : float
        The warp's reference length (lengths and ``radius`` are relative to it, as ε and f).
    screen : bool
        Distances between screen points (the warp's ``distance="screen"``).
    distances : (K, N), optional
        d_k(P) along the surface, for the warp's ``distance="surface"``.
    """
    return residual_field(np.asarray(points, dtype=np.float64) / length, np.asarray(sources, dtype=np.float64) / length,
                          residuals, marker_lengths(markers, screen=screen) / length, radius=radius,
                          distances=None if distances is None else np.asarray(distances, dtype=np.float64) / length)


def conflicts(markers: Sequence, *, radius: float, length: float,
              tolerance: float = 0.1) -> list[tuple[str, str, float, np.ndarray]]:
    """Samples of two markers at one model point whose drawing points differ: no warp meets
    both, and the second stage meets them halfway (their mean residual, :func:`_field`).

    A silhouette that ends on a border shares the border's point there; when the two strokes
    were drawn to different places, that is where. Samples count as one point within 1e-6 ρ
    (as the stage counts them). Returns, per pair of markers, (its first marker's name, the
    second's, the largest gap between their drawing points there in px, that place on the
    drawing (2,)), for gaps above ``tolerance`` px; ``radius`` and ``length`` as for
    :func:`exact_correction` (world points: the warp's world and surface distances).
    """
    sources = np.concatenate([np.atleast_2d(m.model_P) for m in markers])
    drawing_xy = np.concatenate([np.atleast_2d(m.drawing_xy) for m in markers])
    owner = np.concatenate([np.full(len(np.atleast_2d(m.model_P)), i) for i, m in enumerate(markers)])
    tree = cKDTree(sources / (radius * length))
    worst: dict[tuple[int, int], tuple[float, np.ndarray]] = {}
    for i, j in tree.query_pairs(np.sqrt(_ON_SAMPLE), output_type="ndarray"):
        gap = float(np.linalg.norm(drawing_xy[i] - drawing_xy[j]))
        key = (min(owner[i], owner[j]), max(owner[i], owner[j]))
        if owner[i] != owner[j] and gap > tolerance and gap > worst.get(key, (0.0,))[0]:
            worst[key] = (gap, 0.5 * (drawing_xy[i] + drawing_xy[j]))
    return [(markers[a].name, markers[b].name, gap, where) for (a, b), (gap, where) in sorted(worst.items())]
