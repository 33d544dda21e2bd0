"""Motion vectors of the warped model (nodes/motion.py): against motions known analytically
(a sphere slid and turned under an orthographic camera, a camera panning past a plane), a
ball shot whose drawings slide by whole pixels, the rolling ball's texture points found again
on the next frame, the shot's first and last frames, and a single-frame shot refused."""

import numpy as np
import pytest
from sample_shots import add_output, copy_sample_shot

from celtex.graph.cli import main
from celtex.nodes.camera import Camera, look_at_camera
from celtex.nodes.imageio import read_image
from celtex.nodes.mesh import grid_patch, uv_sphere
from celtex.nodes.motion import MOTION_CHANNELS, motion_vectors

WIDTH, HEIGHT, PX_PER_UNIT = 200, 160, 40.0


def orthographic() -> Camera:
    """Looking down -Z from z = 5, 40 pixels a world unit: image x = 40 X + 100, y = 80 - 40 Y."""
    half_w, half_h, near, far = WIDTH / PX_PER_UNIT / 2, HEIGHT / PX_PER_UNIT / 2, 0.1, 20.0
    view = np.eye(4)
    view[2, 3] = -5.0
    projection = np.array([[1 / half_w, 0, 0, 0], [0, 1 / half_h, 0, 0],
                           [0, 0, -2 / (far - near), -(far + near) / (far - near)], [0, 0, 0, 1]])
    return Camera(world_to_camera=view, projection=projection, width=WIDTH, height=HEIGHT)


def vectors_of(mesh, camera, *, previous=None, following=None, coverage=None):
    coverage = np.ones((camera.height, camera.width), np.float32) if coverage is None else coverage
    out, behind = motion_vectors(mesh, camera, coverage, previous=previous, following=following)
    return {name: out[..., k] for k, name in enumerate(MOTION_CHANNELS)}, behind


def moved(mesh, points):
    from dataclasses import replace

    return replace(mesh, points=points)


def seen_of(mesh, camera):
    from celtex.nodes.uv_render import rasterize

    return rasterize([mesh], camera)[2] > 0


def test_a_sphere_slid_under_an_orthographic_camera_moves_every_pixel_by_the_slide():
    ball, camera = uv_sphere(1.0, 48, 24), orthographic()
    slide = np.array([0.25, -0.1, 0.3])  # 10 px right, 4 px down (y up in the world); depth does not show
    v, behind = vectors_of(ball, camera, previous=(moved(ball, ball.points - slide), camera),
                           following=(moved(ball, ball.points + slide), camera))
    seen = seen_of(ball, camera)
    # measured: exactly (10, 4) and (-10, -4) (an affine projection of an exact slide)
    for name, want in (("forward.u", 10.0), ("forward.v", 4.0), ("backward.u", -10.0), ("backward.v", -4.0)):
        assert np.abs(v[name][seen] - want).max() < 1e-4, name
    assert behind == {"forward": 0, "backward": 0}


def test_a_sphere_turning_about_the_view_axis_moves_each_pixel_round_its_centre():
    ball, camera = uv_sphere(1.0, 64, 32), orthographic()
    turn = np.radians(10.0)
    c, s = np.cos(turn), np.sin(turn)
    rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])  # counter-clockwise seen from the camera
    v, _ = vectors_of(ball, camera, following=(moved(ball, ball.points @ rotation.T), camera))
    seen = seen_of(ball, camera)
    rows, cols = np.nonzero(seen)
    dx, dy = cols + 0.5 - WIDTH / 2, rows + 0.5 - HEIGHT / 2  # the pixel centre from the ball's, image space
    # image y is down, so the world's counter-clockwise turn is clockwise on the image
    want_u, want_v = (c - 1) * dx + s * dy, -s * dx + (c - 1) * dy
    error = np.hypot(v["forward.u"][seen] - want_u, v["forward.v"][seen] - want_v)
    assert error.max() < 1e-3, error.max()  # measured 3.7e-6 px, on vectors up to 6.96 px
    assert np.hypot(want_u, want_v).max() > 6.5
    assert np.all(v["backward.u"] == 0) and np.all(v["backward.v"] == 0)  # no frame before: 0


def test_a_camera_panning_past_a_plane_moves_it_the_other_way_by_focal_times_pan_over_depth():
    plane = grid_patch(8.0, 6.0, 16, 12)  # z = 0, facing +Z
    eye = np.array([0.0, 0.0, 4.0])
    camera = look_at_camera(eye, (0.0, 0.0, 0.0), vertical_fov_deg=50, width=WIDTH, height=HEIGHT)
    pan = np.array([0.2, 0.1, 0.0])
    after = look_at_camera(eye + pan, pan, vertical_fov_deg=50, width=WIDTH, height=HEIGHT)
    v, _ = vectors_of(plane, camera, following=(plane, after))
    focal_px = HEIGHT / 2 / np.tan(np.radians(25.0))
    seen = seen_of(plane, camera)
    # a point at depth 4 moves -f d / 4: left by the pan's x, down (image y) by its y; measured 4.3e-8 px
    assert np.abs(v["forward.u"][seen] + focal_px * 0.2 / 4.0).max() < 1e-3
    assert np.abs(v["forward.v"][seen] - focal_px * 0.1 / 4.0).max() < 1e-3


def test_the_vectors_reach_the_covered_edge_and_are_zero_outside_it():
    from scipy.ndimage import binary_dilation

    ball, camera = uv_sphere(1.0, 48, 24), orthographic()
    seen = seen_of(ball, camera)
    coverage = binary_dilation(seen, iterations=2).astype(np.float32) * 0.5
    coverage[seen] = 1.0
    slide = np.array([0.25, 0.0, 0.0])
    v, _ = vectors_of(ball, camera, following=(moved(ball, ball.points + slide), camera), coverage=coverage)
    edge = (coverage > 0) & ~seen
    assert edge.sum() > 100
    assert np.abs(v["forward.u"][edge] - 10.0).max() < 1e-4  # the nearest seen centre's
    assert np.all(v["forward.u"][coverage == 0] == 0) and np.array_equal(v["A"], coverage)


def test_a_point_behind_the_neighbour_camera_has_no_vector_and_is_counted():
    plane = grid_patch(8.0, 6.0, 16, 12)
    camera = look_at_camera((0.0, 0.0, 4.0), (0.0, 0.0, 0.0), vertical_fov_deg=50, width=WIDTH, height=HEIGHT)
    past = look_at_camera((0.0, 0.0, -1.0), (0.0, 0.0, -5.0), vertical_fov_deg=50, width=WIDTH, height=HEIGHT)
    v, behind = vectors_of(plane, camera, previous=(plane, past))
    seen = seen_of(plane, camera)
    assert behind == {"forward": 0, "backward": int(seen.sum())}
    assert np.all(v["backward.u"] == 0) and np.all(v["backward.v"] == 0)


def test_a_model_with_other_points_on_a_neighbour_frame_is_refused():
    ball, camera = uv_sphere(1.0, 48, 24), orthographic()
    with pytest.raises(ValueError, match="same points"):
        motion_vectors(ball, camera, np.ones((HEIGHT, WIDTH), np.float32), following=(uv_sphere(1.0, 32, 16), camera))


# --- on shots -------------------------------------------------------------------------------

def slid_ball(dest, slide: tuple[int, int], frames: int = 3):
    """The ball shot cut to ``frames`` frames, every one frame 1's: its drawing and strokes slid
    by ``slide`` (whole pixels, x right, y down) each frame, the model held at frame 1's pose,
    the camera still; its motion vectors delivered. The warped model's motion is the slide."""
    from pxr import Sdf, Usd, UsdGeom

    from celtex.nodes.imageio import write_png8
    from celtex.nodes.markers_layer import read_strokes, set_stroke_points

    shot = copy_sample_shot("ball", dest)
    folder = shot.parent
    art = read_image(folder / "art" / "0001.png").pixels
    dx, dy = slide
    for f in range(1, frames + 1):
        write_png8(folder / "art" / f"{f:04d}.png", np.roll(art, (dy * (f - 1), dx * (f - 1)), axis=(0, 1)))
    markers = Usd.Stage.Open(str(folder / "markers.usda"))
    for name, (xy, _) in read_strokes(markers, "/Markers/Strokes", 1).items():
        stroke = UsdGeom.BasisCurves(markers.GetPrimAtPath(f"/Markers/Strokes/{name}"))
        for f in range(1, frames + 1):
            set_stroke_points(stroke, f, xy + [dx * (f - 1), dy * (f - 1)])
    markers.GetRootLayer().Save()
    model = Usd.Stage.Open(str(folder / "model.usda"))
    for attr in model.GetPrimAtPath("/Model").GetAttributes():
        if attr.GetNumTimeSamples():
            held = attr.Get(1)
            attr.Clear()
            attr.Set(held)
    model.GetRootLayer().Save()
    layer = Sdf.Layer.FindOrOpen(str(shot))
    layer.endTimeCode = frames
    layer.Save()
    add_output(shot, "MotionVectors", "/Graph/MotionVectors.outputs:vectors", "render/vectors.####.exr")
    return shot


def _vectors(shot, frame):
    image = read_image(shot.parent / "render" / f"vectors.{frame:04d}.exr")
    assert sorted(image.channels) == sorted(MOTION_CHANNELS) and image.colourspace == "data"
    return {name: image.channel(name) for name in MOTION_CHANNELS}


def test_a_drawing_slid_by_whole_pixels_gives_vectors_of_the_slide_and_none_past_the_shot_s_ends(tmp_path):
    shot = slid_ball(tmp_path, (7, -3))
    assert main(["render", str(shot), "--quiet", "--no-sheets"]) == 0
    for frame, forward, backward in ((1, (7, -3), (0, 0)), (2, (7, -3), (-7, 3)), (3, (0, 0), (-7, 3))):
        v = _vectors(shot, frame)
        covered = v["A"] > 0
        assert covered.sum() > 5000
        for name, want in (("forward.u", forward[0]), ("forward.v", forward[1]),
                           ("backward.u", backward[0]), ("backward.v", backward[1])):
            # measured: within 2.0e-5 px of the slide everywhere the render covers (the warp moves
            # the model with its markers, translation for translation)
            assert np.abs(v[name][covered] - want).max() < 1e-3, (frame, name)
        assert np.all(v["forward.u"][~covered] == 0)


def test_the_rolling_ball_s_forward_vectors_land_where_its_texture_point_is_on_the_next_frame(tmp_path):
    """Independent of the vectors' making: the uv-image's st of the next frame, looked up where
    a pixel's forward vector lands, is the pixel's st (the point of the texture found again by
    its st, on the sphere the st wraps onto, to the nearest pixel)."""
    from scipy.ndimage import binary_erosion
    from scipy.spatial import cKDTree

    shot = copy_sample_shot("ball", tmp_path)
    add_output(shot, "MotionVectors", "/Graph/MotionVectors.outputs:vectors", "render/vectors.####.exr")
    add_output(shot, "Aovs", "/Graph/Aovs.outputs:aovs", "render/aovs.####.exr")
    assert main(["render", str(shot), "--frames", "4-5", "--quiet", "--no-sheets"]) == 0
    v = _vectors(shot, 4)

    def on_sphere(frame):
        image = read_image(shot.parent / "render" / f"aovs.{frame:04d}.exr")
        seen = binary_erosion(image.channel("id") > 0, iterations=3)  # away from the silhouette
        s, t = image.channel("st.s"), image.channel("st.t")
        points = np.stack([np.cos(2 * np.pi * s) * np.sin(np.pi * t), np.sin(2 * np.pi * s) * np.sin(np.pi * t),
                           np.cos(np.pi * t)], axis=-1)
        return seen, points

    seen4, st4 = on_sphere(4)
    seen5, st5 = on_sphere(5)
    rows5, cols5 = np.nonzero(seen5)
    nearest = cKDTree(st5[seen5])
    rows, cols = np.nonzero(seen4)
    landing = np.stack([cols + 0.5 + v["forward.u"][seen4], rows + 0.5 + v["forward.v"][seen4]], axis=1)
    col, row = np.floor(landing).astype(int).T
    inside = (0 <= row) & (row < seen5.shape[0]) & (0 <= col) & (col < seen5.shape[1])
    inside[inside] = seen5[row[inside], col[inside]]  # landing on the next frame's ball, away from its edge
    _, found = nearest.query(st4[seen4][inside])
    where = np.stack([cols5[found] + 0.5, rows5[found] + 0.5], axis=1)
    error = np.linalg.norm(landing[inside] - where, axis=1)
    still = np.linalg.norm(np.stack([cols, rows], axis=1)[inside] + 0.5 - where, axis=1)  # without the vectors
    # measured: 96 % land on the next frame's ball; without the vectors the st is 36 px away (median)
    assert inside.mean() > 0.9 and np.median(still) > 20
    # measured: median 0.40 px, 99th percentile 0.73 px, at most 0.94 px: what finding the point at the
    # nearest pixel centre leaves (at most 0.71 px, median 0.38 px for a point anywhere in a pixel)
    assert np.median(error) < 0.5 and np.percentile(error, 99) < 1.0, (np.median(error), np.percentile(error, 99))


def test_a_single_frame_shot_asking_for_motion_vectors_is_an_invalid_shot(tmp_path, capsys):
    from pxr import Sdf

    shot = copy_sample_shot("ball", tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(shot))
    layer.endTimeCode = 1
    layer.Save()
    assert main(["render", str(shot), "--quiet"]) == 0  # not asked for: a single frame renders
    add_output(shot, "MotionVectors", "/Graph/MotionVectors.outputs:vectors", "render/vectors.####.exr")
    capsys.readouterr()
    assert main(["render", str(shot), "--quiet"]) == 2
    err = capsys.readouterr().err
    for said in ("/Graph/MotionVectors.inputs:previous_mesh", "/Graph/MotionVectors.inputs:next_mesh",
                 "frame 1 only", "needs a shot of 2 frames or more", "/Shot/MotionVectors"):
        assert said in err, (said, err)
    assert not list((shot.parent / ".celtex" / "cache").glob("motion_vectors"))
