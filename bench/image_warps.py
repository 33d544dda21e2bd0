"""Traditional 2-D image warps driven by marker correspondences, for comparison with §5.

Both are inverse maps (paper §5.3: "Beier and Neely use inverse mapping"): for each pixel of
the drawing they give the point of the undeformed model's render to sample, so they can only
move the render's pixels about in the image plane — no depth, no self-occlusion.

- :func:`thin_plate_spline`: scipy's RBFInterpolator with the thin-plate kernel through the
  marker samples (drawing → model);
- :func:`field_morph`: Beier and Neely's field morphing (SIGGRAPH 92) on the markers'
  polylines, each segment a feature line.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import RBFInterpolator

#: Beier–Neely weight (length^p / (a + dist))^b: their suggested p in [0, 1], b in [0.5, 2],
#: a a small positive number of pixels.
BN_A, BN_B, BN_P = 1.0, 2.0, 0.5
BN_SEGMENT_PX = 12.0  # feature-line length the markers' polylines are cut into
_CHUNK = 4096  # pixels per vectorized block


def pixel_centres(width: int, height: int) -> np.ndarray:
    """(H*W, 2) image-space pixel centres, row-major."""
    yy, xx = np.mgrid[0:height, 0:width]
    return np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], axis=1).astype(np.float64)


def thin_plate_spline(drawing: np.ndarray, model: np.ndarray, at: np.ndarray, *, smoothing: float = 1.0) -> np.ndarray:
    """Model-image points for drawing points ``at`` (N, 2) by the thin-plate spline through the
    correspondences ``drawing`` (K, 2) -> ``model`` (K, 2). Drawing points closer than a tenth
    of a pixel are merged (the spline would be singular); ``smoothing`` (px², scipy's meaning)
    keeps it from ringing where two markers meet with slightly different model points."""
    _, keep = np.unique(np.round(drawing * 10.0), axis=0, return_index=True)
    spline = RBFInterpolator(drawing[keep], model[keep], kernel="thin_plate_spline", smoothing=smoothing)
    return spline(at)


def feature_lines(polyline: np.ndarray, closed: bool, every: int) -> tuple[np.ndarray, np.ndarray]:
    """Segments (P, Q) joining every ``every``-th point of a polyline (n, 2)."""
    idx = np.arange(0, len(polyline), every)
    if closed:
        idx = np.append(idx, 0)
    elif idx[-1] != len(polyline) - 1:
        idx = np.append(idx, len(polyline) - 1)
    points = polyline[idx]
    return points[:-1], points[1:]


def field_morph(dest_lines: tuple[np.ndarray, np.ndarray], source_lines: tuple[np.ndarray, np.ndarray],
                at: np.ndarray) -> np.ndarray:
    """Beier–Neely field morphing: source-image points for destination points ``at`` (N, 2).

    For each line pair (PQ in the destination, P'Q' in the source) a point X has
    u = (X − P)·(Q − P) / |Q − P|², v = (X − P)·⊥(Q − P) / |Q − P| and maps to
    X' = P' + u (Q' − P') + v ⊥(Q' − P') / |Q' − P'|; the X' are averaged with weights
    (|Q − P|^p / (a + dist))^b, dist the distance from X to the segment PQ.
    """
    P, Q = dest_lines
    Ps, Qs = source_lines
    PQ, PQs = Q - P, Qs - Ps
    length2 = np.einsum("kc,kc->k", PQ, PQ)
    length, length_s = np.sqrt(length2), np.linalg.norm(PQs, axis=1)
    perp, perp_s = np.stack([-PQ[:, 1], PQ[:, 0]], 1), np.stack([-PQs[:, 1], PQs[:, 0]], 1)
    strength = length ** BN_P
    out = np.empty_like(at)
    for start in range(0, len(at), _CHUNK):
        X = at[start:start + _CHUNK, None, :] - P                     # (n, k, 2)
        u = np.einsum("nkc,kc->nk", X, PQ) / length2
        v = np.einsum("nkc,kc->nk", X, perp) / length
        Xs = Ps + u[..., None] * PQs + (v / length_s)[..., None] * perp_s
        dist = np.where(u < 0, np.linalg.norm(X, axis=2),
                        np.where(u > 1, np.linalg.norm(X - PQ, axis=2), np.abs(v)))
        w = (strength / (BN_A + dist)) ** BN_B
        out[start:start + _CHUNK] = np.einsum("nk,nkc->nc", w, Xs) / w.sum(axis=1, keepdims=True)
    return out


def sample_nearest(image: dict[str, np.ndarray], xy: np.ndarray) -> dict[str, np.ndarray]:
    """The uv-image passes u, v, id at the pixels under image-space points (N, 2) (nearest;
    points off the image read as background)."""
    h, w = image["id"].shape
    col, row = np.floor(xy[:, 0]).astype(np.int64), np.floor(xy[:, 1]).astype(np.int64)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    col, row = np.clip(col, 0, w - 1), np.clip(row, 0, h - 1)
    return {name: np.where(inside, image[name][row, col], 0.0) for name in ("u", "v", "id")}
