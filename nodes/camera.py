"""The shot camera as plain arrays: projection into celtex image space and back.

Conventions (DESIGN.md, "Conventions"): image space is in pixels with the origin at the
image's top-left corner, x right, y down; pixel (i, j) covers [i, i+1) x [j, j+1), so a
pixel's centre is (i + 0.5, j + 0.5). Depth is the camera-space distance along the view
axis, positive in front of the camera (USD cameras look down their local -Z).

Matrices here use the column-vector convention (``p' = M @ p``), the transpose of USD's
row-vector ``Gf.Matrix4d``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """A pinhole (or orthographic) camera fitted to an image of ``width`` x ``height`` px.

    ``world_to_camera`` maps world points to camera space; ``projection`` is the OpenGL-style
    clip matrix (camera space to clip space) whose window already matches the image aspect.
    """

    world_to_camera: np.ndarray
    projection: np.ndarray
    width: int
    height: int

    @property
    def camera_to_world(self) -> np.ndarray:
        return np.linalg.inv(self.world_to_camera)

    @property
    def is_orthographic(self) -> bool:
        return bool(self.projection[3, 3] == 1.0)

    def to_camera_space(self, points_world: np.ndarray) -> np.ndarray:
        """World points (N, 3) to camera space (N, 3)."""
        pts = np.asarray(points_world, dtype=np.float64)
        return pts @ self.world_to_camera[:3, :3].T + self.world_to_camera[:3, 3]

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points (N, 3) to image-space pixels (N, 2) and depth (N,)."""
        cam = self.to_camera_space(points_world)
        return self.project_camera_space(cam), -cam[:, 2]

    def project_camera_space(self, cam: np.ndarray) -> np.ndarray:
        """Camera-space points (N, 3) to image-space pixels (N, 2)."""
        hom = np.concatenate([cam, np.ones((len(cam), 1))], axis=1) @ self.projection.T
        ndc = hom[:, :2] / hom[:, 3:4]
        x = (ndc[:, 0] + 1.0) * 0.5 * self.width
        y = (1.0 - ndc[:, 1]) * 0.5 * self.height
        return np.stack([x, y], axis=1)

    def unproject(self, xy: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Image-space pixels (N, 2) at camera depths (N,) back to world points (N, 3).

        The inverse of :meth:`project`: the point on the camera ray through ``xy`` whose
        depth is ``depth``. The warp uses it to move a vertex along the ray through its
        warped screen point while keeping its depth (paper §5).
        """
        xy = np.asarray(xy, dtype=np.float64)
        depth = np.asarray(depth, dtype=np.float64)
        ndc_x = xy[:, 0] / self.width * 2.0 - 1.0
        ndc_y = 1.0 - xy[:, 1] / self.height * 2.0
        p = self.projection
        z = -depth
        if self.is_orthographic:
            x = (ndc_x - p[0, 3] - p[0, 2] * z) / p[0, 0]
            y = (ndc_y - p[1, 3] - p[1, 2] * z) / p[1, 1]
        else:
            # clip.x = p00 x + p02 z (+ p03), clip.w = -z for a perspective matrix
            w = p[3, 2] * z + p[3, 3]
            x = (ndc_x * w - p[0, 2] * z - p[0, 3]) / p[0, 0]
            y = (ndc_y * w - p[1, 2] * z - p[1, 3]) / p[1, 1]
        cam = np.stack([x, y, z], axis=1)
        c2w = self.camera_to_world
        return cam @ c2w[:3, :3].T + c2w[:3, 3]


def camera_from_usd(prim, time, width: int, height: int) -> Camera:
    """Evaluate a ``UsdGeom.Camera`` prim at a time code, fitted to ``width`` x ``height``.

    The vertical aperture is conformed to the image aspect (the horizontal aperture is
    kept), so a pixel is square whatever the camera's film back says.
    """
    from pxr import Gf, UsdGeom

    gf_camera: Gf.Camera = UsdGeom.Camera(prim).GetCamera(time)
    gf_camera.verticalAperture = gf_camera.horizontalAperture * height / width
    frustum = gf_camera.frustum
    view = np.array(frustum.ComputeViewMatrix(), dtype=np.float64).T
    projection = np.array(frustum.ComputeProjectionMatrix(), dtype=np.float64).T
    return Camera(world_to_camera=view, projection=projection, width=int(width), height=int(height))


def define_usd_camera(stage, path: str, *, focal_length_mm: float, horizontal_aperture_mm: float,
                      width: int, height: int, translate=(0.0, 0.0, 10.0), clipping=(0.1, 100.0)):
    """Author a ``UsdGeom.Camera`` looking down -Z from ``translate``, its film back of the
    image's aspect (the inverse of :func:`camera_from_usd`, for building shots); returns it."""
    from pxr import Gf, UsdGeom

    camera = UsdGeom.Camera.Define(stage, path)
    camera.CreateFocalLengthAttr(focal_length_mm)
    camera.CreateHorizontalApertureAttr(horizontal_aperture_mm)
    camera.CreateVerticalApertureAttr(horizontal_aperture_mm * height / width)
    camera.CreateClippingRangeAttr(Gf.Vec2f(*clipping))
    camera.AddTranslateOp().Set(Gf.Vec3d(*translate))
    return camera


def look_at_camera(
    eye, target, up=(0.0, 1.0, 0.0), *, vertical_fov_deg: float, width: int, height: int,
    near: float = 0.1, far: float = 1000.0,
) -> Camera:
    """A perspective camera at ``eye`` looking at ``target``: for tests and shot building."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, true_up, back, eye
    t = 1.0 / np.tan(np.radians(vertical_fov_deg) / 2.0)
    aspect = width / height
    projection = np.array([
        [t / aspect, 0, 0, 0],
        [0, t, 0, 0],
        [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
        [0, 0, -1, 0],
    ])
    return Camera(world_to_camera=np.linalg.inv(c2w), projection=projection, width=width, height=height)
