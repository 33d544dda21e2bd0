"""Analytic surfaces ray cast in numpy at pixel centres: uv-images made independently of OpenGL.

Each surface gives ``intersect(origin, dirs) -> (s, u, v)`` (ray parameter, +inf on a miss)
and ``point(u, v)``. Rays are ``origin + s * dir`` with ``dir`` scaled to unit camera depth,
so ``s`` *is* the depth Z. :func:`render_uv_image` composites surfaces by depth into the
uv-image dict of the silhouette detector's contract.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from celtex.nodes.camera import Camera


def pixel_rays(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Camera centre (3,) and one ray direction (H*W, 3) per pixel centre, at unit depth."""
    rows, cols = np.mgrid[0 : camera.height, 0 : camera.width]
    xy = np.stack([cols.ravel() + 0.5, rows.ravel() + 0.5], axis=1).astype(np.float64)
    eye = camera.camera_to_world[:3, 3]
    at_unit_depth = camera.unproject(xy, np.ones(len(xy)))
    return eye, at_unit_depth - eye


def _frame(axis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return axis, e1, np.cross(axis, e1)


@dataclass
class Sphere:
    """u = longitude / 2π about ``axis`` (periodic), v = polar angle / π from the ``axis`` pole."""

    centre: tuple
    radius: float
    axis: tuple = (0.0, 0.0, 1.0)
    periodic = (True, False)

    def point(self, u, v) -> np.ndarray:
        z, e1, e2 = _frame(self.axis)
        theta, phi = np.pi * np.asarray(v), 2 * np.pi * np.asarray(u)
        local = (np.sin(theta) * np.cos(phi))[:, None] * e1 + (np.sin(theta) * np.sin(phi))[:, None] * e2 + np.cos(theta)[:, None] * z
        return np.asarray(self.centre) + self.radius * local

    def intersect(self, origin, dirs):
        oc = origin - np.asarray(self.centre)
        a = np.einsum("ij,ij->i", dirs, dirs)
        b = 2 * dirs @ oc
        c = oc @ oc - self.radius**2
        disc = b * b - 4 * a * c
        hit = disc >= 0
        s = np.where(hit, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf)
        local = (origin + s[:, None] * dirs - np.asarray(self.centre)) / self.radius
        z, e1, e2 = _frame(self.axis)
        with np.errstate(invalid="ignore"):
            v = np.arccos(np.clip(local @ z, -1, 1)) / np.pi
            u = np.mod(np.arctan2(local @ e2, local @ e1) / (2 * np.pi), 1.0)
        return s, np.where(hit, u, 0.0), np.where(hit, v, 0.0)

    def silhouette_points(self, eye, n: int = 20000) -> np.ndarray:
        """The visible contour: the circle where the cone from ``eye`` touches the sphere (n, 3)."""
        c = np.asarray(self.centre, dtype=np.float64)
        w = np.asarray(eye, dtype=np.float64) - c
        d = np.linalg.norm(w)
        centre = c + (self.radius**2 / d**2) * w
        rho = self.radius * np.sqrt(1 - self.radius**2 / d**2)
        _, e1, e2 = _frame(w)
        ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return centre + rho * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)


@dataclass
class Rectangle:
    """P(u, v) = origin + u * edge_u + v * edge_v, for u, v in [0, 1] (two-sided)."""

    origin: tuple
    edge_u: tuple
    edge_v: tuple
    periodic = (False, False)

    def point(self, u, v) -> np.ndarray:
        return (np.asarray(self.origin) + np.asarray(u)[:, None] * np.asarray(self.edge_u)
                + np.asarray(v)[:, None] * np.asarray(self.edge_v))

    def intersect(self, origin, dirs):
        o, a, b = (np.asarray(x, dtype=np.float64) for x in (self.origin, self.edge_u, self.edge_v))
        n = np.cross(a, b)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = ((o - origin) @ n) / (dirs @ n)
        w = origin + s[:, None] * dirs - o
        gram = np.array([[a @ a, a @ b], [a @ b, b @ b]])
        uv = np.linalg.solve(gram, np.stack([w @ a, w @ b])).T
        inside = np.isfinite(s) & (s > 0) & np.all((uv >= 0) & (uv <= 1), axis=1)
        return np.where(inside, s, np.inf), np.where(inside, uv[:, 0], 0.0), np.where(inside, uv[:, 1], 0.0)


@dataclass
class BentSheet:
    """A carpet like the paper's Figure 3: a sheet extruded along x over a bent profile.

    The profile (in the (z, y) plane, z towards the camera, y up) starts at the front edge
    (v = 0), runs back over a hill on the floor, then curls up, over and forward into a lip
    (v = 1) hanging over the floor. ``u`` runs across the width in x; ``v`` is the arc length
    along the profile. Seen from in front and above it shows four borders, a lower silhouette
    (the hill over the floor behind it) and an upper one (the top of the curl). The profile
    is a fine polyline, so the surface is exactly the ruled surface this class ray casts.
    """

    width: float = 3.0
    segments: int = 400
    periodic = (False, False)

    def __post_init__(self):
        z_floor = np.linspace(3.0, 0.0, self.segments // 2)
        y_floor = 0.5 * np.exp(-(((z_floor - 1.6) / 0.45) ** 2))
        phi = np.linspace(-np.pi / 2, -np.pi / 2 - np.radians(240.0), self.segments // 2 + 1)[1:]
        radius = 0.8
        z_curl, y_curl = radius * np.cos(phi), radius + radius * np.sin(phi)
        self.profile = np.stack([np.concatenate([z_floor, z_curl]), np.concatenate([y_floor, y_curl])], axis=1)
        seg = np.linalg.norm(np.diff(self.profile, axis=0), axis=1)
        self.v_knots = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()

    def profile_at(self, v) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        return np.stack([np.interp(v, self.v_knots, self.profile[:, 0]), np.interp(v, self.v_knots, self.profile[:, 1])], axis=1)

    def point(self, u, v) -> np.ndarray:
        zy = self.profile_at(v)
        x = (np.asarray(u) - 0.5) * self.width
        return np.stack([x, zy[:, 1], zy[:, 0]], axis=1)

    def silhouette_v(self, eye) -> np.ndarray:
        """Profile parameters v where the line from the eye's (z, y) touches the profile."""
        e = np.array([eye[2], eye[1]])
        rel = self.profile - e
        seg = np.diff(self.profile, axis=0)
        side = rel[:-1, 0] * seg[:, 1] - rel[:-1, 1] * seg[:, 0]
        turns = np.nonzero(np.sign(side[1:]) != np.sign(side[:-1]))[0] + 1
        return self.v_knots[turns]

    def intersect(self, origin, dirs, chunk: int = 2048):
        a = self.profile[:-1]
        ab = np.diff(self.profile, axis=0)
        o = np.array([origin[2], origin[1]])
        s_best = np.full(len(dirs), np.inf)
        v_best = np.zeros(len(dirs))
        for start in range(0, len(dirs), chunk):
            d = dirs[start : start + chunk][:, [2, 1]]
            # o + s d = a + lam ab  ->  2x2 solve per (ray, segment) by Cramer's rule
            det = d[:, None, 0] * (-ab[None, :, 1]) - d[:, None, 1] * (-ab[None, :, 0])
            rhs = a[None] - o
            with np.errstate(divide="ignore", invalid="ignore"):
                s = (rhs[..., 0] * (-ab[None, :, 1]) - rhs[..., 1] * (-ab[None, :, 0])) / det
                lam = (d[:, None, 0] * rhs[..., 1] - d[:, None, 1] * rhs[..., 0]) / det
            x = origin[0] + s * dirs[start : start + chunk, 0:1]
            ok = (lam >= 0) & (lam < 1) & (s > 0) & (np.abs(x) <= self.width / 2)
            s = np.where(ok, s, np.inf)
            j = np.argmin(s, axis=1)
            rows = np.arange(len(d))
            s_best[start : start + chunk] = s[rows, j]
            v_best[start : start + chunk] = self.v_knots[j] + lam[rows, j] * (self.v_knots[j + 1] - self.v_knots[j])
        hit = np.isfinite(s_best)
        x = origin[0] + s_best * dirs[:, 0]
        u = np.where(hit, x / self.width + 0.5, 0.0)
        return s_best, u, np.where(hit, v_best, 0.0)


def render_uv_image(camera: Camera, surfaces) -> dict[str, np.ndarray]:
    """The uv-image (u, v, id, Z, P as float32, [row, col]) of ``surfaces`` (ids 1, 2, ...)."""
    eye, dirs = pixel_rays(camera)
    n = len(dirs)
    Z = np.full(n, np.inf)
    u = np.zeros(n)
    v = np.zeros(n)
    ids = np.zeros(n)
    for index, surface in enumerate(surfaces, start=1):
        s, su, sv = surface.intersect(eye, dirs)
        nearer = s < Z
        Z[nearer], u[nearer], v[nearer], ids[nearer] = s[nearer], su[nearer], sv[nearer], index
    covered = np.isfinite(Z)
    P = np.where(covered[:, None], eye + np.where(covered, Z, 0.0)[:, None] * dirs, 0.0)
    shape = (camera.height, camera.width)
    return {
        "u": u.reshape(shape).astype(np.float32), "v": v.reshape(shape).astype(np.float32),
        "id": ids.reshape(shape).astype(np.float32), "Z": Z.reshape(shape).astype(np.float32),
        "P": P.reshape(*shape, 3).astype(np.float32),
    }
