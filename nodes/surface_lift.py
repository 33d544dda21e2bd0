"""Parameter-space points lifted onto the model's surface (paper §6.3).

An extra marker is drawn on the model in parameter space: a curve of (u, v) values, not a
feature the silhouette detector found. To take part in the warp it needs, like any model
marker, the 3-D surface point under each of its samples (for the distances d(t) of eq. 3)
and that point's projection (the origin M(t) of eq. 1). :func:`lift_st` finds, for each
(u, v), the mesh triangle that contains it in parameter space and interpolates the triangle's
3-D vertices with the same barycentric weights, the inverse of the linear st interpolation
the renderer applies inside each triangle (§3b: the model's global parameterization).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .mesh import TriMesh

def _barycentric(p: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (C, 3) of 2-D points ``p`` (C, 2) in triangles ``corners``
    (C, 3, 2); NaN for a triangle with no area in parameter space."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
        l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
    bary = np.stack([1.0 - l1 - l2, l1, l2], axis=1)
    bary[np.abs(den) <= 1e-300] = np.nan
    return bary


def _nearest_on_triangles(p: np.ndarray, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points ``p`` (C, 2) and triangles ``corners`` (C, 3, 2): the barycentric
    coordinates (C, 3) of the nearest point of each triangle, and its distance (C,) (0
    inside; inf for a triangle with no area)."""
    bary = _barycentric(p, corners)
    inside = np.all(bary >= 0.0, axis=1)
    a, b = corners, np.roll(corners, -1, axis=1)                            # edges a -> b
    edge = b - a
    length2 = np.einsum("nej,nej->ne", edge, edge)
    t = np.clip(np.einsum("nej,nej->ne", p[:, None] - a, edge) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    foot = a + t[..., None] * edge                                          # (C, 3 edges, 2)
    distance = np.linalg.norm(foot - p[:, None], axis=2)
    e = np.argmin(distance, axis=1)
    rows = np.arange(len(p))
    edge_bary = np.zeros_like(bary)
    edge_bary[rows, e] = 1.0 - t[rows, e]
    edge_bary[rows, (e + 1) % 3] = t[rows, e]
    flat = np.isnan(bary).any(axis=1)
    return (np.where(inside[:, None], bary, edge_bary),
            np.where(flat, np.inf, np.where(inside, 0.0, distance[rows, e])))


def lift_st(mesh: TriMesh, st, *, max_gap: float | None = None) -> np.ndarray:
    """The mesh's world-space surface points at parameter-space points (§6.3).

    Candidates for each point are the triangles whose st centroid lies within the largest
    centroid-to-corner distance of any triangle plus ``max_gap`` (``cKDTree``
    pairs within that distance), which is sure to include the triangle that contains it; the nearest point of
    every candidate is computed at once (the point itself when inside) and the nearest
    candidate taken. Its barycentric coordinates interpolate the triangle's 3-D corners. On
    a periodic direction u (or v) is taken modulo 1 first.

    A mesh's st need not cover its whole parameter domain: a uv-sphere's pole, one point
    split into a vertex per u, leaves gaps between its fan triangles. A point in such a gap,
    within ``max_gap`` of a triangle in parameter space, is lifted to the nearest point of
    the nearest triangle.

    Parameters
    ----------
    mesh : TriMesh
        The undeformed model (seam-split, so every triangle's st is continuous).
    st : (N, 2)
        Parameter-space points (u, v).
    max_gap : float, optional
        How far outside every triangle, in parameter space, a point may lie; by default half
        the median st length of the triangles' edges.

    Returns
    -------
    (N, 3) float64
        World-space points on the mesh, exact on the mesh's own piecewise-linear surface.

    Raises
    ------
    ValueError
        For st that is not a finite (N, 2) array, or a point farther than ``max_gap`` from
        every triangle in parameter space (outside the model's parameter domain or in a
        hole), named by its index and value.
    """
    st = np.array(st, dtype=np.float64)
    if st.ndim != 2 or st.shape[1] != 2 or not np.all(np.isfinite(st)):
        raise ValueError(f"st points must be a finite (N, 2) array, got shape {st.shape}")
    for axis, periodic in enumerate((mesh.periodic_u, mesh.periodic_v)):
        if periodic:
            st[:, axis] %= 1.0
    corners = mesh.st[mesh.triangles]                                        # (T, 3, 2)
    if max_gap is None:
        max_gap = 0.5 * float(np.median(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2)))
    centroids = corners.mean(axis=1)
    radius = float(np.linalg.norm(corners - centroids[:, None], axis=2).max())
    pairs = cKDTree(st).sparse_distance_matrix(cKDTree(centroids), radius * (1.0 + 1e-9) + max_gap,
                                               output_type="ndarray")
    point, triangle = pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)
    counts = np.bincount(point, minlength=len(st))
    bary, distance = _nearest_on_triangles(st[point], corners[triangle])
    order = np.lexsort((distance, point))                                   # per point, nearest first
    has = counts > 0
    best = np.zeros(len(st), dtype=np.int64)
    best[has] = order[np.searchsorted(point[order], np.flatnonzero(has))]
    found = has & (np.where(has, distance[best] if len(distance) else np.inf, np.inf) <= max_gap)
    if not np.all(found):
        bad = int(np.flatnonzero(~found)[0])
        raise ValueError(f"{np.count_nonzero(~found)} st point(s) lie on no triangle of the model, "
                         f"the first #{bad} at (u, v) = ({st[bad, 0]:.6g}, {st[bad, 1]:.6g})")
    return np.einsum("nk,nkc->nc", bary[best], mesh.points[mesh.triangles[triangle[best]]])
