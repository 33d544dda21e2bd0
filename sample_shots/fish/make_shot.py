"""Make the fish shot: a rigid fish that seems to bend as it swims (paper §7, Figure 15).

The model is crude and rigid, as in the paper: an ellipsoid body with a checkerboard
texture, three fins as planar quads (dorsal, tail, and a pectoral fin on the near side) and
two eyes as spheres, all under one transform that only drifts along and turns the fish back
and forth (a yaw of ±20°) about a fixed roll of 35° (its back leans toward the camera). The
eyes stand off the head so that neither is hidden: the far one shows above the head, the
near one inside its outline. Each part is its own layer in graph.usda, all sharing one
drawing.

The drawings are designed here as curves, not rendered from the model: per frame an ellipse
sized like the body's, a fuller head, fin edges bowed outwards and eye circles, all
carried through a travelling-wave bend of the fish's midline (the tail swings most, the
head hardly moves), then inked with a pen line of varying width that wobbles a little,
hidden parts left out. The artist's rough strokes (each drawn line traced loosely, a few
pixels off the ink) go into markers.usda, time-sampled per frame, with one scope of marker
pairs per layer under /Markers/Pairs.

The fins are semi-transparent through a hand-painted matte in their texture's alpha, so the
reeds of the plate show through them (§7).

Run from anywhere: ``python sample_shots/fish/make_shot.py``. It writes art/, the textures,
plate.png and the USD layers beside this file.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom
from scipy.spatial import cKDTree

from celtex.graph.provenance import stamp_layer
from celtex.graph.registry import registry
from celtex.nodes.camera import define_usd_camera
from celtex.nodes.imageio import write_png8
from celtex.nodes.mesh import TriMesh, grid_patch, uv_sphere, write_usd_mesh
from celtex.nodes.markers_layer import define_pair, define_stroke, set_stroke_points

HERE = Path(__file__).resolve().parent
#: Every layer gets a defaultPrim, upAxis Y and metersPerUnit 0.01 (celtex.graph.provenance.stamp_layer),
#: so that USD's validators accept it: centimetres, in which the cameras' lens values are millimetres.
WIDTH, HEIGHT = 480, 320
FRAMES = range(1, 13)
FOCAL_MM, APERTURE_MM, CAMERA_Z = 35.0, 36.0, 7.5
FOCAL_PX = WIDTH * FOCAL_MM / APERTURE_MM

BODY_AXES = np.array([2.0, 0.8, 0.45])  # semi-axes of the body: length (x), height (y), width (z)
ROLL_DEG = 35.0
YAW_DEG = 20.0
EYE_RADIUS = 0.12
#: The eyes stand off the head, one each side, placed so that under the roll the far one shows
#: whole above the head's outline and the near one whole inside it: neither is hidden.
EYES = {"EyeNear": np.array([0.85, 0.74, 0.68]), "EyeFar": np.array([0.85, 0.74, -0.68])}


@dataclass(frozen=True)
class Fin:
    """A fin: a planar quad given by its corners (u, v) = (0,0), (1,0), (0,1), (1,1) at depth z.

    ``drawn`` lists the borders the drawing inks, each with the model marker selector it is
    paired with; ``base`` says which st axis runs from the body out (0: u, from u = 1 to 0;
    1: v, from v = 0 to 1), for the rays of its texture.
    """

    corners: tuple[tuple[float, float], ...]
    z: float
    drawn: tuple[str, ...]
    base: int


FINS = {
    "FinTop": Fin(((-0.75, 0.72), (0.45, 0.76), (-1.05, 1.38), (-0.15, 1.28)), 0.0,
                  ("border:u0", "border:v1", "border:u1"), 1),
    "FinTail": Fin(((-2.85, -0.75), (-1.95, -0.13), (-2.85, 0.8), (-1.95, 0.13)), 0.0,
                   ("border:u0", "border:v0", "border:v1"), 0),
    "FinSide": Fin(((-0.4, -0.2), (0.45, 0.0), (-0.4, 0.2), (0.45, 0.28)), 0.62,
                   ("border:u0", "border:u1", "border:v0", "border:v1"), 0),
}
#: Layers in the composite's order; depth decides per pixel where they overlap.
LAYERS = ("Body", "FinTop", "FinTail", "FinSide", "EyeFar", "EyeNear")


# --- the model -----------------------------------------------------------------------

def body_mesh() -> TriMesh:
    """The body: a uv-sphere turned so its poles lie on x (tail v = 0, nose v = 1), scaled to
    the ellipsoid; u runs round the body and is periodic. The turn (x, y, z) -> (y, -x, z) is
    a rotation, so the triangles stay counter-clockwise from outside."""
    sphere = uv_sphere(1.0, 48, 24)
    x, y, z = sphere.points.T
    return replace(sphere, points=np.column_stack([y, -x, z]) * BODY_AXES)


def fin_mesh(fin: Fin, n: int = 10) -> TriMesh:
    """A planar quad, bilinear between its corners in the plane z = fin.z, n x n cells."""
    patch = grid_patch(1.0, 1.0, n, n)
    u, v = patch.st.T
    c00, c10, c01, c11 = (np.asarray(c, dtype=np.float64) for c in fin.corners)
    xy = (np.outer((1 - u) * (1 - v), c00) + np.outer(u * (1 - v), c10)
          + np.outer((1 - u) * v, c01) + np.outer(u * v, c11))
    return replace(patch, points=np.column_stack([xy, np.full(len(xy), fin.z)]))


def rotation(frame: float) -> np.ndarray:
    """The fish's rotation at a frame: roll about x first, then the swimming yaw about y."""
    yaw = np.radians(YAW_DEG * np.sin(2 * np.pi * (frame - 1) / len(FRAMES)))
    roll = np.radians(ROLL_DEG)
    ry = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    return ry @ rx


def centre(frame: float) -> np.ndarray:
    """The fish's origin in world space: it drifts to the right and bobs a little."""
    t = (frame - 1) / (len(FRAMES) - 1)
    return np.array([0.07 + 0.7 * t, 0.1 + 0.08 * np.sin(2 * np.pi * t), 0.0])


def to_world(local: np.ndarray, frame: float) -> np.ndarray:
    return np.asarray(local, dtype=np.float64) @ rotation(frame).T + centre(frame)


def project(world: np.ndarray) -> np.ndarray:
    """The shot camera's projection into image pixels (origin top-left, y down)."""
    world = np.atleast_2d(world)
    scale = FOCAL_PX / (CAMERA_Z - world[:, 2])
    return np.column_stack([WIDTH / 2 + scale * world[:, 0], HEIGHT / 2 - scale * world[:, 1]])


# --- the drawing ---------------------------------------------------------------------

def body_ellipse(frame: float, t: np.ndarray) -> np.ndarray:
    """The body's designed outline before the animator's changes: the ellipse the rotated
    ellipsoid casts along the view axis, scaled to pixels at the fish's depth."""
    axes = rotation(frame) * BODY_AXES  # columns: the body's semi-axes in world space
    spread = (axes @ axes.T)[:2, :2]
    lower = np.linalg.cholesky(spread)
    ring = np.stack([np.cos(t), np.sin(t)], axis=1) @ lower.T
    scale = FOCAL_PX / (CAMERA_Z - centre(frame)[2])
    return project(centre(frame))[0] + scale * ring * [1.0, -1.0]


def bend(points: np.ndarray, frame: float) -> np.ndarray:
    """The animator's bend: carry image points through a travelling wave of the midline.

    In the frame of the fish's projected axis (s along it from the centre, h across), the
    midline is displaced by w(s) = a ((s_head - s) / L)² sin(2π s / λ - φ), growing from the
    head to the tail and travelling tailwards as φ advances one turn per swim cycle; a point
    at (s, h) goes to the bent midline plus h along its normal. The head is drawn 10% fuller.
    """
    c = project(centre(frame))[0]
    axis = project(to_world([[1.0, 0.0, 0.0]], frame))[0] - project(to_world([[0.0, 0.0, 0.0]], frame))[0]
    axis /= np.linalg.norm(axis)
    normal = np.array([-axis[1], axis[0]])
    rel = np.asarray(points, dtype=np.float64) - c
    s, h = rel @ axis, rel @ normal
    half = BODY_AXES[0] * FOCAL_PX / CAMERA_Z
    phase = 2 * np.pi * (frame - 1) / len(FRAMES)
    wavelength, amplitude = 3.2 * half, 16.0

    def midline(s):
        return amplitude * ((half - s) / (2 * half)) ** 2 * np.sin(2 * np.pi * s / wavelength - phase)

    w = midline(s)
    slope = (midline(s + 0.5) - midline(s - 0.5))
    h = h * (1.0 + 0.1 * np.clip(s / half, -1.0, 1.0))
    bent_normal = np.stack([-slope, np.ones_like(s)], axis=1) / np.hypot(slope, 1.0)[:, None]
    bent_normal = bent_normal[:, :1] * axis + bent_normal[:, 1:] * normal
    return c + s[:, None] * axis + w[:, None] * normal + h[:, None] * bent_normal


def wobble(curve: np.ndarray, seed: int, *, amount: float = 0.8, closed: bool) -> np.ndarray:
    """A pen that wobbles a little: a low-frequency offset along the curve's normal."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, len(curve), endpoint=not closed)
    offset = amount * sum(np.sin(2 * np.pi * k * t + p) / k for k, p in zip((2, 3, 5), rng.uniform(0, 2 * np.pi, 3)))
    tangent = np.gradient(curve, axis=0)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) / np.linalg.norm(tangent, axis=1, keepdims=True)
    return curve + offset[:, None] * normal


def inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Whether each point lies inside a closed polygon (even-odd rule), vectorized."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    px, py = points[:, :1], points[:, 1:]
    crosses = (a[:, 1] > py) != (b[:, 1] > py)
    x_at = a[:, 0] + (py - a[:, 1]) * (b[:, 0] - a[:, 0]) / np.where(a[:, 1] == b[:, 1], 1.0, b[:, 1] - a[:, 1])
    return np.count_nonzero(crosses & (px < x_at), axis=1) % 2 == 1


def body_outline(frame: float, n: int = 720) -> np.ndarray:
    """The drawn body outline (closed, (n, 2) px): the ellipse, bent, with a fuller head."""
    return bend(body_ellipse(frame, np.linspace(0, 2 * np.pi, n, endpoint=False)), frame)


def fin_edge(name: str, border: str, frame: float, n: int = 200) -> np.ndarray:
    """A drawn fin edge (open, (n, 2) px): the quad's border in the design, bowed outwards
    (away from the fin's middle) by 6% of its length, then bent with the body."""
    fin = FINS[name]
    axis, value = {"border:u0": (0, 0.0), "border:u1": (0, 1.0), "border:v0": (1, 0.0), "border:v1": (1, 1.0)}[border]
    t = np.linspace(0.0, 1.0, n)
    st = np.column_stack([np.full(n, value), t] if axis == 0 else [t, np.full(n, value)])
    c00, c10, c01, c11 = (np.asarray(c) for c in fin.corners)
    u, v = st.T
    xy = np.outer((1 - u) * (1 - v), c00) + np.outer(u * (1 - v), c10) + np.outer((1 - u) * v, c01) + np.outer(u * v, c11)
    middle = np.mean(fin.corners, axis=0)
    chord = xy[-1] - xy[0]
    out = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
    out *= np.sign(np.dot(out, xy[n // 2] - middle))
    xy = xy + np.outer(0.06 * np.linalg.norm(chord) * np.sin(np.pi * t), out)
    return bend(project(to_world(np.column_stack([xy, np.full(n, fin.z)]), frame)), frame)


def eye_outline(name: str, frame: float, n: int = 240) -> np.ndarray:
    """A drawn eye (closed, (n, 2) px): a circle 8% larger than the eye's projected size,
    round the bent projection of its centre."""
    centre_px = project(to_world(EYES[name][None], frame))
    scale = FOCAL_PX / (CAMERA_Z - to_world(EYES[name][None], frame)[0, 2])
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return bend(centre_px, frame) + 1.08 * EYE_RADIUS * scale * np.stack([np.cos(t), np.sin(t)], axis=1)


def drawn_lines(frame: int) -> dict[str, tuple[np.ndarray, bool, float]]:
    """Every inked line of a frame: {stroke name: (visible points (N, 2), closed, pen width)}.

    Hidden parts are left out as an animator would: the fins' edges inside the body.
    """
    body = wobble(body_outline(frame), frame, closed=True)
    near = wobble(eye_outline("EyeNear", frame), 50 + frame, amount=0.4, closed=True)
    far = wobble(eye_outline("EyeFar", frame), 70 + frame, amount=0.4, closed=True)
    lines = {"body": (body, True, 2.8), "eye_near": (near, True, 2.2), "eye_far": (far, True, 2.2)}
    for name, fin in FINS.items():
        for k, border in enumerate(fin.drawn):
            edge = wobble(fin_edge(name, border, frame), 10 * k + 100 * frame, amount=0.5, closed=False)
            if name != "FinSide":
                edge = edge[~inside(edge, body)]
            lines[stroke_name(name, border)] = (edge, False, 2.3)
    return lines


def stroke_name(layer: str, border: str) -> str:
    return f"{layer[0].lower()}{layer[1:]}_{border.split(':')[1]}"


def ink(lines: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Antialiased ink coverage (H, W) of dense polylines with a pen width per point: a pixel
    is covered by its distance to the nearest pen sample, less that sample's half width."""
    points = np.concatenate([p for p, _ in lines])
    width = np.concatenate([w for _, w in lines])
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    centres = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], axis=1)
    dist, idx = cKDTree(points).query(centres, distance_upper_bound=6.0)
    found = np.isfinite(dist)
    half = np.where(found, width[np.minimum(idx, len(width) - 1)] / 2.0, 0.0)
    return np.clip(half + 0.5 - np.where(found, dist, 99.0), 0.0, 1.0).reshape(HEIGHT, WIDTH)


def densify(points: np.ndarray, closed: bool, step: float = 0.25) -> np.ndarray:
    """Resample a polyline every ``step`` px or closer, so the pen samples touch."""
    pts = np.concatenate([points, points[:1]]) if closed else points
    seg = np.diff(pts, axis=0)
    gaps = np.linalg.norm(seg, axis=1)
    keep = gaps < 4.0  # a hidden stretch was cut out here: do not ink across it
    steps = np.maximum(1, np.ceil(gaps / step)).astype(int) * keep
    t = np.concatenate([np.arange(k) / k for k in steps if k])
    start = np.repeat(pts[:-1], steps, axis=0)
    return np.concatenate([start + t[:, None] * np.repeat(seg, steps, axis=0), pts[-1:]])


def make_art(frame: int, lines: dict) -> np.ndarray:
    """The frame's drawing: the lines inked with a pen whose width swells and thins by a
    quarter every 90 px or so."""
    pen = []
    for k, (points, closed, width) in enumerate(lines.values()):
        dense = densify(points, closed)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
        pressure = 1.0 + 0.25 * np.sin(2 * np.pi * s / 90.0 + frame + k)
        pen.append((dense, width * pressure))
    coverage = ink(pen)
    paper, pen_colour = np.array([0.97, 0.96, 0.92]), np.array([0.08, 0.07, 0.1])
    return paper * (1 - coverage[..., None]) + pen_colour * coverage[..., None]


def rough_stroke(points: np.ndarray, closed: bool, seed: int, n: int = 16) -> np.ndarray:
    """The artist's loose trace of an inked line: n points along it, each 1.5-3.5 px off.

    An open line is traced along its longest visible run, starting and ending on the ink 3 px inside
    its ends and close to the ink there, so the trace does not turn the corner onto the
    next edge of a fin.
    """
    if not closed:
        runs = np.split(np.arange(len(points)), np.nonzero(np.linalg.norm(np.diff(points, axis=0), axis=1) > 4.0)[0] + 1)
        points = points[max(runs, key=len)]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        inset = min(3.0, 0.2 * s[-1])
        points = points[(s >= inset) & (s <= s[-1] - inset)]
        n = int(np.clip(s[-1] / 6.0, 4, n))
    index = np.linspace(0, len(points), n, endpoint=False).astype(int) if closed else np.linspace(0, len(points) - 1, n).astype(int)
    picked = points[index]
    tangent = np.gradient(picked, axis=0)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1) / np.linalg.norm(tangent, axis=1, keepdims=True)
    rng = np.random.default_rng(seed)
    offset = rng.uniform(1.5, 3.5, (n, 1)) * rng.choice([-1, 1], (n, 1))
    if not closed:
        offset[[0, -1]] *= 0.3
    return picked + normal * offset


# --- textures and plate ----------------------------------------------------------------

def make_body_texture(width: int = 512, height: int = 256) -> np.ndarray:
    """The paper's simple checkerboard: 12 squares round the body (u), 10 along it (v),
    orange and cream, painted with slightly uneven edges."""
    v, u = np.mgrid[0:height, 0:width] / np.array([height, width])[:, None, None]
    rng = np.random.default_rng(3)
    brush = 0.004 * np.sin(2 * np.pi * (u * 7 + v * 5 + rng.uniform()))
    check = (np.floor((u + brush) * 12) + np.floor((v + brush) * 10)) % 2
    tex = np.where(check[..., None] == 0, [0.95, 0.45, 0.1], [0.98, 0.9, 0.72])
    return np.clip(tex + rng.normal(0, 0.012, (height, width, 1)), 0, 1)


def make_fin_texture(base: int, size: int = 256) -> np.ndarray:
    """A fin: red-orange rays on a paler membrane (RGB) and a hand-painted matte (A) that is
    about 0.85 opaque at the body and fades to about 0.3 at the fin's outer edge, the rays
    more opaque than the membrane between them.

    ``base`` 1: the fin grows along v from v = 0 (dorsal); 0: along u from u = 1 (tail, side).
    """
    v, u = np.mgrid[0:size, 0:size] / size
    v = 1.0 - v  # image row 0 is the top of the texture: v = 1
    out, across = (v, u) if base == 1 else (1.0 - u, v)
    rng = np.random.default_rng(11 + base)
    ray = 0.5 + 0.5 * np.cos(2 * np.pi * (9 * across + 0.02 * np.sin(7 * out + rng.uniform(0, 6))))
    colour = np.array([0.98, 0.72, 0.35]) * (1 - ray[..., None]) + np.array([0.85, 0.25, 0.08]) * ray[..., None]
    matte = (0.85 - 0.55 * out) * (0.75 + 0.25 * ray) + 0.03 * np.sin(13 * out + 5 * across)
    return np.concatenate([colour, np.clip(matte, 0.0, 1.0)[..., None]], axis=2)


def make_eye_texture(width: int = 128, height: int = 64) -> np.ndarray:
    """An eye: white, with a dark pupil round the north pole (v > 0.8) and a small highlight
    in it. The eye is turned so its pole looks forward and out toward the viewer, which also
    keeps the sphere's poles off its silhouette."""
    v, u = np.mgrid[0:height, 0:width] / np.array([height, width])[:, None, None]
    v = 1.0 - v
    tex = np.full((height, width, 3), 0.96)
    tex[v > 0.8] = [0.05, 0.05, 0.08]
    tex[(v > 0.86) & (v < 0.93) & (np.abs(u - 0.6) < 0.06)] = [1.0, 1.0, 1.0]
    return tex


def make_plate() -> np.ndarray:
    """Under water: a blue gradient, a sandy bottom and reeds swaying up from it."""
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    t = yy / HEIGHT
    plate = np.array([0.45, 0.75, 0.8]) * (1 - t[..., None]) + np.array([0.08, 0.3, 0.45]) * t[..., None]
    floor = HEIGHT - 34 + 6 * np.sin(xx / 37.0)
    plate[yy > floor] = [0.76, 0.68, 0.48]
    rng = np.random.default_rng(5)
    for x0 in np.arange(12.0, WIDTH, 26.0) + rng.uniform(-8, 8, len(np.arange(12.0, WIDTH, 26.0))):
        top = rng.uniform(30, 150)
        sway = rng.uniform(6, 16) * ((floor - yy) / HEIGHT) ** 2 * np.sin(yy / rng.uniform(25, 45) + rng.uniform(0, 6))
        halfwidth = rng.uniform(2.0, 3.5) * np.clip((floor - yy) / (floor - top), 0.2, 1.0)
        reed = (np.abs(xx - x0 - sway) < halfwidth) & (yy > top) & (yy <= floor)
        plate[reed] = np.array([0.15, 0.45, 0.12]) * rng.uniform(0.8, 1.3)
    return plate


# --- the USD layers --------------------------------------------------------------------

def write_model() -> None:
    model = Usd.Stage.CreateNew(str(HERE / "model.usda"))
    fish = UsdGeom.Xform.Define(model, "/Fish")
    translate, yaw, roll = fish.AddTranslateOp(), fish.AddRotateYOp(), fish.AddRotateXOp()
    roll.Set(ROLL_DEG)
    for f in FRAMES:
        translate.Set(Gf.Vec3d(*centre(f)), f)
        yaw.Set(float(YAW_DEG * np.sin(2 * np.pi * (f - 1) / len(FRAMES))), f)
    write_usd_mesh(model, "/Fish/Body", body_mesh())
    for name, fin in FINS.items():
        write_usd_mesh(model, f"/Fish/{name}", fin_mesh(fin))
    for name, position in EYES.items():
        eye = write_usd_mesh(model, f"/Fish/{name}", uv_sphere(EYE_RADIUS, 24, 12))
        eye.AddTranslateOp().Set(Gf.Vec3d(*position))
        eye.AddRotateYOp().Set(30.0)  # the pole (pupil), turned from +y to +z, looks forward and out
        eye.AddRotateXOp().Set(90.0)
    stamp_layer(model.GetRootLayer(), "Fish")
    model.GetRootLayer().Save()


def write_camera() -> None:
    camera = Usd.Stage.CreateNew(str(HERE / "camera.usda"))
    define_usd_camera(camera, "/Camera", focal_length_mm=FOCAL_MM, horizontal_aperture_mm=APERTURE_MM,
                      width=WIDTH, height=HEIGHT, translate=(0, 0, CAMERA_Z))
    stamp_layer(camera.GetRootLayer(), "Camera")
    camera.GetRootLayer().Save()


def write_markers(lines_per_frame: dict[int, dict]) -> None:
    markers = Usd.Stage.CreateNew(str(HERE / "markers.usda"))
    markers.SetInterpolationType(Usd.InterpolationTypeHeld)
    UsdGeom.Scope.Define(markers, "/Markers")
    for k, name in enumerate(lines_per_frame[FRAMES[0]]):
        closed = lines_per_frame[FRAMES[0]][name][1]
        stroke = define_stroke(markers, f"/Markers/Strokes/{name}", closed=closed)
        for f in FRAMES:
            points = lines_per_frame[f][name][0]
            set_stroke_points(stroke, f, rough_stroke(points, closed, 1000 * f + k, n=24 if name == "body" else 12))
    pairs = {"Body": [("outline", "silhouette:0", "body")],
             "EyeNear": [("outline", "silhouette:0", "eye_near")],
             "EyeFar": [("outline", "silhouette:0", "eye_far")]}
    for name, fin in FINS.items():
        pairs[name] = [(border.split(":")[1], border, stroke_name(name, border)) for border in fin.drawn]
    for layer in LAYERS:
        for pair_name, model_marker, stroke in pairs[layer]:
            define_pair(markers, f"/Markers/Pairs/{layer}/{pair_name}", model=model_marker,
                        drawing=f"/Markers/Strokes/{stroke}")
    stamp_layer(markers.GetRootLayer(), "Markers")
    markers.GetRootLayer().Save()


#: The fin textures by the st axis their rays run along (Fin.base).
FIN_TEXTURES = {1: "fin_dorsal.png", 0: "fin.png"}
#: Each layer's texture (its model prim is /Fish/<layer>, its marker pairs /Markers/Pairs/<layer>).
LAYER_ASSETS = {"Body": "body.png", "EyeFar": "eye.png", "EyeNear": "eye.png",
                **{name: FIN_TEXTURES[fin.base] for name, fin in FINS.items()}}


def _node(name: str, node_type: str, body: str, indent: str = "    ") -> str:
    schema = "Celtex" + "".join(part.capitalize() for part in node_type.split("_"))
    version = registry().get(node_type).version  # the version this celtex's node computes
    lines = [f'def {schema} "{name}"', "{", f'    uniform token node:type = "{node_type}"',
             f"    uniform int node:typeVersion = {version}", *("    " + line for line in body.strip().splitlines()), "}"]
    return "\n".join(indent + line for line in lines)


def write_graph() -> None:
    """graph.usda: the standard graph's stages with one chain per layer (§7: the layers
    "share the same hand-drawn art"): one Scan, Trace and FitDrawing of the drawing; per
    layer UvRender -> Silhouette -> FitModel -> Ghostbust -> Warp -> Render of its own mesh,
    with its own marker pairs; one Composite of all the layers (nearer over farther) and its Preview."""
    chains = []
    for layer in LAYERS:
        g, model = f"/Graph/{layer}", f"</Fish/{layer}>"
        nodes = [
            _node("UvRender", "uv_render", f"rel inputs:model = {model}\nrel inputs:camera = </Camera>\ntoken outputs:uv"),
            _node("Silhouette", "silhouette", f"token inputs:uv.connect = <{g}/UvRender.outputs:uv>\ntoken outputs:chains"),
            _node("FitModel", "fit", f"token inputs:chains.connect = <{g}/Silhouette.outputs:chains>\ntoken outputs:markers"),
            _node("Ghostbust", "ghostbust", f"token inputs:markers.connect = <{g}/FitModel.outputs:markers>\ntoken outputs:markers"),
            _node("Warp", "warp", f"token inputs:model_markers.connect = <{g}/Ghostbust.outputs:markers>\n"
                  "token inputs:drawing_markers.connect = </Graph/FitDrawing.outputs:markers>\n"
                  f"rel inputs:model = {model}\nrel inputs:camera = </Camera>\n"
                  f"rel inputs:pairs = </Markers/Pairs/{layer}>\ntoken outputs:mesh"),
            _node("Render", "render", f"token inputs:mesh.connect = <{g}/Warp.outputs:mesh>\n"
                  f"rel inputs:model = {model}\nrel inputs:camera = </Camera>\n"
                  f"asset inputs:texture = @./{LAYER_ASSETS[layer]}@\ntoken outputs:beauty"),
        ]
        chains.append(f'    def Scope "{layer}"\n    {{\n' + "\n\n".join(_node_indent(n) for n in nodes) + "\n    }")
    renders, uvs, markers = (", ".join(f"</Graph/{layer}/{node}.outputs:{output}>" for layer in LAYERS)
                             for node, output in (("Render", "beauty"), ("UvRender", "uv"), ("Ghostbust", "markers")))
    shared = [
        _node("Scan", "scan", "asset inputs:art.timeSamples = {\n" + "".join(f"    {f}: @./art/{f:04d}.png@,\n" for f in FRAMES)
              + "}\ntoken outputs:ink"),  # one file per frame: USD resolves each (it cannot resolve ####)
        _node("Trace", "trace", "token inputs:ink.connect = </Graph/Scan.outputs:ink>\n"
              "rel inputs:strokes = </Markers/Strokes>\ntoken outputs:traces"),
        _node("FitDrawing", "fit", "token inputs:chains.connect = </Graph/Trace.outputs:traces>\n"
              "float inputs:max_error = 1.5\ntoken outputs:markers"),  # pixel chains round 8 px eyes
        _node("Composite", "composite", f"token inputs:layers.connect = [{renders}]\n"
              "token inputs:ink.connect = </Graph/Scan.outputs:ink>\nasset inputs:plate = @./plate.png@\n"
              "token outputs:frame"),
        _node("Preview", "preview", "token inputs:image.connect = </Graph/Composite.outputs:frame>\ntoken outputs:preview"),
        _node("ContactRow", "contact_row", "token inputs:ink.connect = </Graph/Scan.outputs:ink>\n"
              f"token inputs:uv.connect = [{uvs}]\n"
              f"token inputs:model_markers.connect = [{markers}]\n"
              "token inputs:drawing_markers.connect = </Graph/FitDrawing.outputs:markers>\n"
              f"token inputs:layers.connect = [{renders}]\n"
              "token inputs:frame.connect = </Graph/Composite.outputs:frame>\ntoken outputs:row"),
        _node("ContactSheet", "contact_sheet", "token inputs:rows.connect = </Graph/ContactRow.outputs:row>\n"
              "token outputs:sheet"),
    ]
    doc = ("The fish's graph (paper §7, Figure 15): its body, three fins and two eyes rendered as\n"
           "    separate layers that share one drawing; written by make_shot.py. The model prims are\n"
           "    under </Fish>, the camera at </Camera>, the strokes under </Markers/Strokes> and each\n"
           "    layer's marker pairs under </Markers/Pairs/<layer>>.")
    text = (f'#usda 1.0\n(\n    defaultPrim = "Graph"\n    doc = """{doc}"""\n    metersPerUnit = 0.01\n    upAxis = "Y"\n)\n\ndef Scope "Graph"\n{{\n'
            + "\n\n".join(shared[:3]) + "\n\n" + "\n\n".join(chains) + "\n\n" + "\n\n".join(shared[3:]) + "\n}\n")
    (HERE / "graph.usda").write_text(text)


def _node_indent(text: str) -> str:
    return "\n".join("    " + line for line in text.splitlines())


def main() -> None:
    (HERE / "art").mkdir(exist_ok=True)
    lines = {f: drawn_lines(f) for f in FRAMES}
    for f in FRAMES:
        write_png8(HERE / "art" / f"{f:04d}.png", make_art(f, lines[f]))
    write_png8(HERE / "body.png", make_body_texture())
    for base, name in FIN_TEXTURES.items():
        write_png8(HERE / name, make_fin_texture(base))
    write_png8(HERE / "eye.png", make_eye_texture())
    write_png8(HERE / "plate.png", make_plate())
    write_model()
    write_camera()
    write_markers(lines)
    write_graph()
    print(f"wrote the fish shot's drawings, textures, plate and layers in {HERE}")


if __name__ == "__main__":
    main()
