"""Camera projection: USD cameras evaluated into celtex image space."""

import numpy as np
from pxr import Gf, Usd, UsdGeom

from celtex.nodes.camera import camera_from_usd, look_at_camera


def _usd_camera(stage, focal=50.0, h_ap=36.0, translate=(0, 0, 10)):
    cam = UsdGeom.Camera.Define(stage, "/Cam")
    cam.CreateFocalLengthAttr(focal)
    cam.CreateHorizontalApertureAttr(h_ap)
    UsdGeom.Xformable(cam).AddTranslateOp().Set(Gf.Vec3d(*translate))
    return cam.GetPrim()


def test_point_on_axis_lands_on_image_centre_and_depth_is_distance():
    stage = Usd.Stage.CreateInMemory()
    cam = camera_from_usd(_usd_camera(stage), Usd.TimeCode.Default(), 640, 480)
    xy, depth = cam.project(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -5.0]]))
    np.testing.assert_allclose(xy, [[320, 240], [320, 240]], atol=1e-9)
    np.testing.assert_allclose(depth, [10.0, 15.0], atol=1e-9)


def test_pinhole_projection_matches_focal_length_over_aperture():
    stage = Usd.Stage.CreateInMemory()
    cam = camera_from_usd(_usd_camera(stage, focal=50.0, h_ap=36.0), Usd.TimeCode.Default(), 720, 360)
    # a point 1 unit right and 1 unit up, 10 units away: x = f/ap * X/Z * width
    xy, _ = cam.project(np.array([[1.0, 1.0, 0.0]]))
    px_per_unit = 50.0 / 36.0 * 720 / 10.0
    np.testing.assert_allclose(xy[0], [360 + px_per_unit, 180 - px_per_unit], atol=1e-6)


def test_unproject_inverts_project():
    cam = look_at_camera((3, 2, 8), (0, 0, 0), vertical_fov_deg=40, width=512, height=384)
    pts = np.random.default_rng(1).uniform(-2, 2, size=(50, 3))
    xy, depth = cam.project(pts)
    np.testing.assert_allclose(cam.unproject(xy, depth), pts, atol=1e-9)
