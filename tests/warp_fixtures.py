"""Analytic shapes, cameras and markers for the warp tests (paper §5, §6; Figures 6, 9, 11).

Meshes are plain arrays (points (V, 3), triangles (T, 3), st (V, 2)) from a parametric
surface on a (u, v) grid. Model markers are computed analytically as dense 3-D curves with
their st — silhouettes as the points where the view ray is tangent to the surface — and
projected with the camera; drawing markers are those projections under a known smooth map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from celtex.nodes.camera import Camera, look_at_camera
from celtex.nodes.warp_equations import MarkerPairSamples
from celtex.nodes.warp_pairs import pair_samples_from_polylines

DENSE = 2001  # points per analytic curve


@dataclass
class Mesh:
    points: np.ndarray
    triangles: np.ndarray
    st: np.ndarray

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(np.ptp(self.points, axis=0)))


@dataclass
class Curve:
    """A dense model marker: its 3-D points, st, and whether it is closed."""

    name: str
    P: np.ndarray
    st: np.ndarray
    closed: bool = False


def grid_surface(surface: Callable[[np.ndarray, np.ndarray], np.ndarray], nu: int, nv: int) -> Mesh:
    """Triangulate ``surface(u, v) -> (..., 3)`` on an (nu + 1) x (nv + 1) grid of [0, 1]^2."""
    u, v = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    points = surface(u, v).reshape(-1, 3)
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return Mesh(points, triangles, np.stack([u.ravel(), v.ravel()], 1))


# --- the ball (Figure 11) -------------------------------------------------------------------

def sphere(u, v, centre=(0.0, 0.0, 0.0), radius=1.0):
    """u: longitude / 2π (periodic), v: from the south pole (0) to the north pole (1)."""
    lon, colat = 2 * np.pi * u, np.pi * (1 - v)
    return np.asarray(centre) + radius * np.stack(
        [np.sin(colat) * np.cos(lon), np.cos(colat), np.sin(colat) * np.sin(lon)], axis=-1)


def sphere_st(points, centre=(0.0, 0.0, 0.0), radius=1.0):
    p = (np.asarray(points) - centre) / radius
    return np.stack([np.arctan2(p[:, 2], p[:, 0]) / (2 * np.pi) % 1.0,
                     1 - np.arccos(np.clip(p[:, 1], -1, 1)) / np.pi], axis=1)


def sphere_silhouette(eye, centre=(0.0, 0.0, 0.0), radius=1.0, n=DENSE) -> Curve:
    """The perspective silhouette of a sphere: the circle of tangency of the view cone."""
    eye, centre = np.asarray(eye, float), np.asarray(centre, float)
    axis = eye - centre
    dist = np.linalg.norm(axis)
    axis /= dist
    a = np.cross(axis, [0.0, 1.0, 0.0] if abs(axis[1]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(axis, a)
    theta = np.linspace(0, 2 * np.pi, n, endpoint=False)
    r = radius * np.sqrt(1 - (radius / dist) ** 2)
    P = centre + radius ** 2 / dist * axis + r * (np.cos(theta)[:, None] * a + np.sin(theta)[:, None] * b)
    return Curve("silhouette", P, sphere_st(P, centre, radius), closed=True)


BALL_EYE = (0.0, 0.6, 6.0)


def ball_camera() -> Camera:
    return look_at_camera(BALL_EYE, (0, 0, 0), vertical_fov_deg=30.0, width=640, height=480)


def ball_mesh(n_lon=48, n_lat=24) -> Mesh:
    return grid_surface(sphere, n_lon, n_lat)


# --- the carpet: a sheet bent round a cylinder (Figures 2, 3) ---------------------------------

CARPET_EYE = (0.3, 0.5, 4.5)
CARPET_WIDTH, CARPET_RADIUS, CARPET_HALF_ANGLE = 2.4, 1.0, 1.65


def carpet(u, v):
    """A sheet of width 2.4 bent round the x axis: angle θ = 1.65 (2v - 1) about it."""
    theta = CARPET_HALF_ANGLE * (2 * v - 1)
    return np.stack([CARPET_WIDTH * (u - 0.5), CARPET_RADIUS * np.sin(theta),
                     CARPET_RADIUS * np.cos(theta)], axis=-1)


def carpet_camera() -> Camera:
    return look_at_camera(CARPET_EYE, (0, 0, 0.3), vertical_fov_deg=35.0, width=640, height=480)


def carpet_silhouette_v() -> tuple[float, float]:
    """v of the lower and upper silhouettes: N·(P - E) = R - e_y sin θ - e_z cos θ = 0,
    independent of u, so both silhouettes are lines of constant v."""
    _, ey, ez = CARPET_EYE
    rho, phi = np.hypot(ey, ez), np.arctan2(ey, ez)
    half = np.arccos(CARPET_RADIUS / rho)
    return tuple((np.array([phi - half, phi + half]) / CARPET_HALF_ANGLE + 1) / 2)


def carpet_curves() -> list[Curve]:
    """The four borders and the two silhouettes (the paper's six carpet markers)."""
    s = np.linspace(0, 1, DENSE)
    one, zero = np.ones_like(s), np.zeros_like(s)
    v_low, v_up = carpet_silhouette_v()
    st = {
        "border u=0": (zero, s), "border u=1": (one, s), "border v=0": (s, zero), "border v=1": (s, one),
        "lower silhouette": (s, np.full_like(s, v_low)), "upper silhouette": (s, np.full_like(s, v_up)),
    }
    return [Curve(name, carpet(u, v), np.stack([u, v], 1)) for name, (u, v) in st.items()]


def carpet_mesh(nu=40, nv=60) -> Mesh:
    return grid_surface(carpet, nu, nv)


def bend(xy: np.ndarray, camera: Camera, amount: float = 0.12) -> np.ndarray:
    """A smooth bend of the image: x and y pushed by parabolas of the other coordinate."""
    c = np.array([camera.width, camera.height]) / 2
    r = (xy - c) / camera.height
    return xy + amount * camera.height * np.stack([r[:, 1] ** 2, -r[:, 0] ** 2], axis=1)


# --- a flat carpet on the floor (Figure 9) ----------------------------------------------------

def floor_carpet(u, v):
    return np.stack([2.0 * (u - 0.5), np.zeros_like(u), 1.5 * (0.5 - v)], axis=-1)


def floor_camera() -> Camera:
    return look_at_camera((0.0, 2.5, 3.0), (0, 0, 0), vertical_fov_deg=35.0, width=640, height=480)


def floor_curves() -> list[Curve]:
    s = np.linspace(0, 1, DENSE)
    one, zero = np.ones_like(s), np.zeros_like(s)
    st = {"border v=0": (s, zero), "border u=1": (one, s), "border v=1": (s, one), "border u=0": (zero, s)}
    return [Curve(name, floor_carpet(u, v), np.stack([u, v], 1)) for name, (u, v) in st.items()]


# --- a sheet folded like a hairpin (Figure 6) -------------------------------------------------

FOLD_GAP = 1.0


def hairpin(u, v):
    """Front sheet z = 0 from y = 1 down to -1, a half turn of radius 0.5 below, back sheet
    z = -1 from y = -1 up to 1; v is arc length along that profile over its total length."""
    turn = np.pi * FOLD_GAP / 2
    s = v * (4.0 + turn)
    y_front, y_back = 1.0 - s, -1.0 + (s - 2.0 - turn)
    angle = np.clip((s - 2.0) / turn, 0, 1) * np.pi
    y_turn, z_turn = -1.0 - FOLD_GAP / 2 * np.sin(angle), -FOLD_GAP / 2 * (1 - np.cos(angle))
    y = np.where(s < 2.0, y_front, np.where(s > 2.0 + turn, y_back, y_turn))
    z = np.where(s < 2.0, 0.0, np.where(s > 2.0 + turn, -FOLD_GAP, z_turn))
    return np.stack([2.0 * (u - 0.5), y, z], axis=-1)


def hairpin_v(y: float, back: bool) -> float:
    turn = np.pi * FOLD_GAP / 2
    s = (y + 1.0 + 2.0 + turn) if back else (1.0 - y)
    return s / (4.0 + turn)


def hairpin_camera() -> Camera:
    return look_at_camera((0.0, 0.0, 5.0), (0, 0, 0), vertical_fov_deg=30.0, width=640, height=480)


def hairpin_curve(name: str, y: float, back: bool) -> Curve:
    u = np.linspace(0.1, 0.9, DENSE)
    v = np.full_like(u, hairpin_v(y, back))
    return Curve(name, hairpin(u, v), np.stack([u, v], 1))


# --- markers ----------------------------------------------------------------------------------

def marker_pair(curve: Curve, camera: Camera, drawing: Callable[[np.ndarray], np.ndarray], *,
                samples: int = 256, weight: float = 1.0, st_periodic=(False, False)) -> MarkerPairSamples:
    """A pair from a dense model curve; its drawing marker is ``drawing`` of its projection."""
    xy, _ = camera.project(curve.P)
    return pair_samples_from_polylines(curve.name, xy, curve.P, curve.st, drawing(xy), samples=samples,
                                       weight=weight, closed=curve.closed, st_periodic=st_periodic)


def squash(camera: Camera, sx: float = 1.25, sy: float = 0.75, centre=(0.0, 0.0, 0.0)):
    """The image scaled by (sx, sy) about the projected ``centre``."""
    c, _ = camera.project(np.atleast_2d(centre))
    return lambda xy: c + (xy - c) * [sx, sy]


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray, closed: bool) -> np.ndarray:
    """Euclidean distance from each point to a polyline (independent of the warp's code).

    Exact, without trying every segment: a segment nearer than the nearest vertex (at d0)
    has an end within d0 + the longest segment's length, so only segments ending at the
    vertices in that ball are measured."""
    if closed:
        polyline = np.vstack([polyline, polyline[:1]])
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    tree = cKDTree(polyline)
    d0 = tree.query(points)[0]
    near = tree.query_ball_point(points, d0 + np.linalg.norm(ab, axis=1).max() + 1e-9)
    point = np.repeat(np.arange(len(points)), [len(n) for n in near])
    vertex = np.concatenate([np.asarray(n, dtype=int) for n in near])
    point, segment = np.concatenate([point, point]), np.concatenate([vertex - 1, vertex])  # the segments at each vertex
    keep = (segment >= 0) & (segment < len(a))
    point, segment = point[keep], segment[keep]
    length2 = np.maximum(np.einsum("nc,nc->n", ab, ab), 1e-300)[segment]  # a repeated vertex: t = 0
    t = np.clip(np.einsum("nc,nc->n", points[point] - a[segment], ab[segment]) / length2, 0, 1)
    d = np.linalg.norm(points[point] - (a[segment] + t[:, None] * ab[segment]), axis=1)
    best = np.full(len(points), np.inf)
    np.minimum.at(best, point, d)
    return best


def polyline_length(polyline: np.ndarray, closed: bool) -> float:
    if closed:
        polyline = np.vstack([polyline, polyline[:1]])
    return float(np.linalg.norm(np.diff(polyline, axis=0), axis=1).sum())
