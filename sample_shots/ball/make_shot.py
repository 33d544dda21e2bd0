"""Make the ball shot: a beach ball bouncing along a road, squashing and stretching (paper §7,
Figure 11).

The drawings are designed here as curves — an ellipse per frame, squashed on contact and
stretched in flight, drawn with a pen line of varying width that wobbles a little — not by
rendering the model's outline. The model is a plain sphere (u periodic) that rolls and
follows the bounce without any squash; the warp supplies the squash. The artist's rough
strokes (the outline traced loosely, a few pixels off the ink) go into markers.usda,
time-sampled per frame, with one marker pair: the outline and the model's silhouette.

Run from anywhere: ``python sample_shots/ball/make_shot.py``. It writes art/, texture.png,
plate.png and the USD layers beside this file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom
from scipy.spatial import cKDTree

from celtex.graph.provenance import stamp_layer
from celtex.nodes.camera import define_usd_camera
from celtex.nodes.imageio import write_png8
from celtex.nodes.mesh import uv_sphere, write_usd_mesh
from celtex.nodes.markers_layer import define_pair, define_stroke, set_stroke_points

HERE = Path(__file__).resolve().parent
#: Every layer gets a defaultPrim, upAxis Y and metersPerUnit 0.01 (celtex.graph.provenance.stamp_layer),
#: so that USD's validators accept it: centimetres, in which the cameras' lens values are millimetres.
WIDTH, HEIGHT = 480, 320
FRAMES = range(1, 13)
RADIUS_PX = 42.0
GROUND_Y = 276.0
FOCAL_MM, APERTURE_MM, CAMERA_Z = 35.0, 36.0, 10.0
FOCAL_PX = WIDTH * FOCAL_MM / APERTURE_MM


def bounce(frame: int) -> tuple[float, float, float, float]:
    """Centre (x, y) of the drawn ball and its squash/stretch (sx, sy) at a frame.

    Two bounces: contact on frames 1, 7 and (almost) 13; the ball squashes to 1.25 x 0.75
    on contact and stretches along its motion just before and after.
    """
    t = (frame - 1) / 6.0  # one bounce per 6 frames
    phase = t % 1.0
    height = 150.0 * 4.0 * phase * (1.0 - phase)
    x = 70.0 + 28.0 * (frame - 1)
    if phase == 0.0:
        sx, sy = 1.25, 0.75
    elif phase < 0.2 or phase > 0.8:
        sx, sy = 0.88, 1.14
    else:
        sx, sy = 1.0, 1.0
    y = GROUND_Y - RADIUS_PX * sy - height
    return x, y, sx, sy


def outline(frame: int, n: int = 720, *, wobble: float = 1.0, seed: int = 0) -> np.ndarray:
    """The drawn outline: an ellipse with a small low-frequency wobble, (n, 2) pixels."""
    x, y, sx, sy = bounce(frame)
    theta = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    rng = np.random.default_rng(seed + frame)
    phases = rng.uniform(0, 2 * np.pi, 3)
    r = 1.0 + wobble / RADIUS_PX * sum(np.sin(k * theta + p) / k for k, p in zip((3, 5, 7), phases))
    return np.stack([x + RADIUS_PX * sx * r * np.cos(theta), y + RADIUS_PX * sy * r * np.sin(theta)], axis=1)


def draw_lines(curves: list[np.ndarray], widths: list[np.ndarray]) -> np.ndarray:
    """Antialiased ink coverage (H, W) of closed polylines with a per-point pen width."""
    points = np.concatenate(curves)
    width = np.concatenate(widths)
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    centres = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], axis=1)
    dist, idx = cKDTree(points).query(centres, distance_upper_bound=8.0)
    half = np.where(np.isfinite(dist), width[np.minimum(idx, len(width) - 1)] / 2.0, 0.0)
    coverage = np.clip(half + 0.5 - np.where(np.isfinite(dist), dist, 99.0), 0.0, 1.0)
    return coverage.reshape(HEIGHT, WIDTH)


def make_art(frame: int) -> np.ndarray:
    curve = outline(frame)
    t = np.linspace(0, 2 * np.pi, len(curve), endpoint=False)
    width = 2.6 + 0.9 * np.sin(2 * t + frame) + 0.4 * np.sin(5 * t)
    ink = draw_lines([curve], [width])
    paper = np.array([0.97, 0.96, 0.92])
    pen = np.array([0.08, 0.07, 0.1])
    return paper * (1 - ink[..., None]) + pen * ink[..., None]


def make_texture(size: int = 512) -> np.ndarray:
    """A hand-painted-looking beach ball: six coloured gores in u, white caps at the poles.

    Gore edges and the caps' rims wander a little, as a brush would leave them, and the paint
    has a faint grain; a small valve sits on the north cap.
    """
    v, u = np.mgrid[0:size, 0:size] / size
    v = 1.0 - v  # image row 0 is the top of the texture: v = 1
    colours = np.array([[0.85, 0.12, 0.1], [0.98, 0.85, 0.15], [0.1, 0.35, 0.8],
                        [0.95, 0.95, 0.92], [0.1, 0.6, 0.3], [0.95, 0.5, 0.1]])
    rng = np.random.default_rng(7)
    phase = rng.uniform(0, 2 * np.pi, 4)
    brush = 0.006 * np.sin(2 * np.pi * 2 * v + phase[0]) + 0.003 * np.sin(2 * np.pi * 5 * v + phase[1])
    tex = colours[np.floor(((u + brush) % 1.0) * 6).astype(int) % 6]
    rim = 0.015 * np.sin(2 * np.pi * 3 * u + phase[2]) + 0.006 * np.sin(2 * np.pi * 7 * u + phase[3])
    cap = (v < 0.12 + rim) | (v > 0.88 - rim)
    tex[cap] = [0.97, 0.97, 0.95]
    valve = (v > 0.955) & (np.abs(u - 0.3) < 0.04)
    tex[valve] = [0.75, 0.75, 0.78]
    grain = rng.normal(0, 0.012, (size, size, 1))
    return np.clip(tex + grain, 0, 1)


def make_plate() -> np.ndarray:
    """A desert highway: sky gradient, distant mesas, the road."""
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH] / np.array([HEIGHT, WIDTH])[:, None, None]
    sky = np.array([0.55, 0.75, 0.95]) * (1 - yy[..., None]) + np.array([0.95, 0.85, 0.7]) * yy[..., None]
    plate = sky.copy()
    horizon = 0.62 + 0.05 * np.sin(xx * 9) * (np.sin(xx * 3) > 0)
    plate[yy > horizon] = [0.8, 0.6, 0.4]
    plate[yy > 0.8] = [0.45, 0.43, 0.42]
    plate[(yy > 0.88) & (yy < 0.895) & ((xx * 12) % 1 < 0.5)] = [0.95, 0.9, 0.5]
    return plate


def rough_stroke(frame: int, n: int = 18) -> np.ndarray:
    """The artist's loose trace of the outline: n points, each 2-4 px off the ink."""
    curve = outline(frame, n=n, wobble=0.0, seed=100)
    rng = np.random.default_rng(1000 + frame)
    x, y, _, _ = bounce(frame)
    radial = curve - [x, y]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    return curve + radial * rng.uniform(2.0, 4.0, (n, 1)) * rng.choice([-1, 1], (n, 1))


def world_centre(frame: int) -> tuple[float, float, float]:
    x, y, _, sy = bounce(frame)
    y_model = GROUND_Y - RADIUS_PX - (GROUND_Y - RADIUS_PX * sy - y)  # the unsquashed ball's centre
    return ((x - WIDTH / 2) * CAMERA_Z / FOCAL_PX, (HEIGHT / 2 - y_model) * CAMERA_Z / FOCAL_PX, 0.0)


def write_layers() -> None:
    radius = RADIUS_PX * CAMERA_Z / FOCAL_PX
    model = Usd.Stage.CreateNew(str(HERE / "model.usda"))
    xform = UsdGeom.Xform.Define(model, "/Model")
    translate, roll = xform.AddTranslateOp(), xform.AddRotateZOp()
    xform.AddRotateXOp().Set(35.0)  # the ball's pole tipped towards the camera, so its caps show
    for f in FRAMES:
        c = world_centre(f)
        translate.Set(Gf.Vec3d(*c), f)
        roll.Set(-np.degrees(c[0] / radius), f)  # rolling without slipping
    write_usd_mesh(model, "/Model/Mesh", uv_sphere(radius, 48, 24))
    stamp_layer(model.GetRootLayer(), "Model")
    model.GetRootLayer().Save()

    camera = Usd.Stage.CreateNew(str(HERE / "camera.usda"))
    define_usd_camera(camera, "/Camera", focal_length_mm=FOCAL_MM, horizontal_aperture_mm=APERTURE_MM,
                      width=WIDTH, height=HEIGHT, translate=(0, 0, CAMERA_Z))
    stamp_layer(camera.GetRootLayer(), "Camera")
    camera.GetRootLayer().Save()

    markers = Usd.Stage.CreateNew(str(HERE / "markers.usda"))
    markers.SetInterpolationType(Usd.InterpolationTypeHeld)
    UsdGeom.Scope.Define(markers, "/Markers")
    stroke = define_stroke(markers, "/Markers/Strokes/outline", closed=True)
    for f in FRAMES:
        set_stroke_points(stroke, f, rough_stroke(f))
    define_pair(markers, "/Markers/Pairs/outline", model="silhouette:0", drawing="/Markers/Strokes/outline")
    stamp_layer(markers.GetRootLayer(), "Markers")
    markers.GetRootLayer().Save()


def main() -> None:
    (HERE / "art").mkdir(exist_ok=True)
    for f in FRAMES:
        write_png8(HERE / "art" / f"{f:04d}.png", make_art(f))
    write_png8(HERE / "texture.png", make_texture())
    write_png8(HERE / "plate.png", make_plate())
    write_layers()
    print(f"wrote the ball shot's drawings, texture, plate and layers in {HERE}")


if __name__ == "__main__":
    main()
