"""The bench's synthetic frame: the paper's carpet (Figures 2, 3) at a chosen resolution and
triangle count, with a drawing made by bending its markers.

The model is :func:`celtex.nodes.mesh.bent_sheet` (four borders, an upper and a lower
silhouette, a roll that occludes itself); the drawing's strokes follow the model markers
pushed by the smooth image bend of tests/warp_fixtures.py, so every stage of §3 (c)–(f) has
real work to do: silhouettes and borders to find, chains to fit and ghostbust, ink to trace,
a warp, a textured render and a composite.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from celtex.nodes.camera import Camera, look_at_camera  # noqa: E402
from celtex.nodes.curves import MarkerCurve  # noqa: E402
from celtex.nodes.mesh import TriMesh, bent_sheet  # noqa: E402
from warp_fixtures import bend  # noqa: E402

EYE, TARGET, FOV = (0.9, 1.3, 4.4), (0.0, 0.35, 0.0), 40.0
INK_WIDTH = 3.0  # px, the drawn pen line
STROKE_STEP = 12  # px between the points of the artist's rough strokes


def carpet(triangles: int) -> TriMesh:
    """The curled carpet with about ``triangles`` triangles (n_u : n_v = 2 : 3, two per cell)."""
    n_u = max(2, round(np.sqrt(triangles / 2 * 2 / 3)))
    n_v = max(2, round(triangles / 2 / n_u))
    return bent_sheet(2.0, 3.0, 1.0, n_u, n_v)


def camera(size: int) -> Camera:
    """A square ``size`` x ``size`` view of the carpet from the front, at about the roll's height."""
    return look_at_camera(EYE, TARGET, vertical_fov_deg=FOV, width=size, height=size)


def drawn_curve(marker: MarkerCurve, cam: Camera) -> np.ndarray:
    """The drawing's version of a model marker: its dense samples under the image bend (n, 2)."""
    n = max(64, int(marker.length()))
    t = np.linspace(0.0, 1.0, n, endpoint=not marker.closed)
    return bend(marker.evaluate(t), cam)


def ink_coverage(curves: list[np.ndarray], shape: tuple[int, int], width: float = INK_WIDTH) -> np.ndarray:
    """Antialiased ink coverage (H, W) of polylines drawn with a pen of ``width`` px."""
    dense = np.concatenate([_densify(c) for c in curves])
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    centres = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], axis=1)
    dist, _ = cKDTree(dense).query(centres, distance_upper_bound=width + 2.0)
    return np.clip(width / 2 + 0.5 - np.minimum(dist, 99.0), 0.0, 1.0).reshape(h, w).astype(np.float32)


def rough_stroke(curve: np.ndarray, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """The artist's rough stroke over a drawn line: a point every STROKE_STEP px, about 1 px off."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    at = np.linspace(0.0, arc[-1], max(2, int(arc[-1] / STROKE_STEP) + 1))
    points = np.stack([np.interp(at, arc, curve[:, k]) for k in (0, 1)], axis=1)
    points += rng.normal(scale=1.0, size=points.shape)
    h, w = shape
    return np.clip(points, 0.5, [w - 0.5, h - 0.5])


def checker_texture(size: int = 512, cells: int = 16) -> np.ndarray:
    """A two-colour checkerboard, scene-linear RGB (size, size, 3) float32."""
    i, j = np.mgrid[0:size, 0:size] * cells // size
    odd = ((i + j) % 2).astype(np.float32)[..., None]
    return (odd * np.float32([0.8, 0.35, 0.1]) + (1 - odd) * np.float32([0.1, 0.3, 0.6])).astype(np.float32)


def _densify(curve: np.ndarray, step: float = 0.5) -> np.ndarray:
    """Points along a polyline at most ``step`` px apart."""
    seg = np.diff(curve, axis=0)
    n = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / step).astype(int))
    frac = np.concatenate([np.arange(k) / k for k in n])
    start = np.repeat(np.arange(len(seg)), n)
    return np.vstack([curve[start] + frac[:, None] * seg[start], curve[-1:]])
