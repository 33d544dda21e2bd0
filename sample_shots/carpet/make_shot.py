"""Make the carpet shot: a magic carpet at the foot of a staircase stands up, bends its
head over and looks around (paper §7, Figure 14; the carpet of Figures 2, 3 and 9).

Two carpets are designed here, both swept surfaces ``x = (u - 1/2) w(v)``, ``(y, z) =
profile(v)`` whose profile is a chain of straight runs and bends (:func:`profile`): a floor
run, a rise, a head bent forward over the top (the *upper silhouette*), a flap hanging in
front and a lip curling out at its foot (its bottom is the *lower silhouette*, its top edge
the back border v = 1), turned about the vertical to look around (:func:`surface`).

* The **model** (model.usda) is the crude one (§3b): a 12 x 40 quad grid with st, posed by
  :func:`model_pose` per frame as time-sampled points, with no squash, a stiff neck and
  straight sides.
* The **drawings** (art/) are the animator's carpet, posed by :func:`drawn_pose`: the
  same feature arrangement (four borders, an upper and a lower silhouette, §3) but
  eased in and out between the keys where the model moves linearly, squashed as it
  crouches, stretched as it stands, the head bent further, leaning into the look and
  widened, the sides bowed. Its ink lines are the analytic feature curves of that
  design — the border curves u = 0, 1 and v = 0, 1 and the silhouette rulings where the
  surface turns away from the eye — projected by the shot camera; only *which parts are
  hidden* is decided with a depth map of the designed surface (:func:`drawn_features`).
  They are inked with a pen line of varying width that wobbles a little.

The artist's rough strokes (each feature traced loosely, a few pixels off the ink) go into
markers.usda, time-sampled per frame and held, with six to eight marker pairs a frame (the
four borders, the upper and lower silhouettes, and the head's sides where the head hides
the top of the rise and its u borders show as pieces of their own). Each names its model
marker by a selector time-sampled per frame (``border:u0:1``, ``silhouette:0`` ...: index 0
is the longest marker of the label), chosen as the artist would, looking at the model's
markers (:func:`model_choices`).

Run from anywhere: ``python sample_shots/carpet/make_shot.py``. It writes art/,
texture.png, plate.png and the USD layers beside this file.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from celtex.nodes.camera import Camera, look_at_camera
from celtex.nodes.mesh import TriMesh, grid_patch

HERE = Path(__file__).resolve().parent
#: Every layer gets a defaultPrim, upAxis Y and metersPerUnit 0.01 (celtex.graph.provenance.stamp_layer),
#: so that USD's validators accept it: centimetres, in which the cameras' lens values are millimetres.
WIDTH, HEIGHT = 480, 360
FRAMES = range(1, 13)
N_U, N_V = 12, 40
EYE, TARGET = (0.0, 1.7, 5.2), (0.0, 0.8, 0.0)
VERTICAL_FOV = 32.0
#: The carpet narrows by this fraction over the last fifth of its length, to its tip (v = 1),
#: as a worn runner does: the lip sits a little inside the head's sides.
TAPER = 0.2


def camera() -> Camera:
    """The shot camera: in front of the carpet, above it, looking slightly down."""
    return look_at_camera(EYE, TARGET, vertical_fov_deg=VERTICAL_FOV, width=WIDTH, height=HEIGHT)


@dataclass(frozen=True)
class Pose:
    """One pose of a carpet: lengths of the profile's runs and bends, the turn of the head.

    ``floor``, ``rise``, ``flap``: straight run lengths; ``head_radius``, ``head_turn``
    (degrees): the bend forward over the top; ``lip_radius``, ``lip_turn``: the curl out at
    the flap's foot; ``yaw``: the head's turn about the vertical (degrees, about +y),
    reached gradually over the rise; ``lean``: sideways shift of the head (world units);
    ``width`` at the floor and ``head_width`` at the head; ``bow``: outward bulge of the
    sides halfway up the rise.
    """

    floor: float
    rise: float
    head_radius: float
    head_turn: float
    flap: float
    lip_radius: float
    lip_turn: float
    yaw: float = 0.0
    lean: float = 0.0
    width: float = 1.6
    head_width: float = 1.6
    bow: float = 0.0


def profile(pose: Pose, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The profile (y, z) at fractions v of its length, and the height fraction of each v.

    The profile starts at the carpet's front edge on the floor (z = +floor, y = 0) heading
    back (-z), bends up through 90 degrees (radius 0.15), rises, bends forward over the head
    by ``head_turn``, hangs down as the flap and curls out by ``lip_turn`` (turning the
    other way). The heading is integrated along the arc length from the curvature.
    """
    runs = [(pose.floor, 0.0), (0.15 * np.pi / 2, 1 / 0.15), (pose.rise, 0.0),
            (pose.head_radius * np.radians(pose.head_turn), 1 / pose.head_radius), (pose.flap, 0.0),
            (pose.lip_radius * np.radians(pose.lip_turn), -1 / pose.lip_radius)]
    lengths = np.array([r[0] for r in runs])
    ends = np.cumsum(lengths)
    s = np.linspace(0.0, ends[-1], 4001)
    curvature = np.array([r[1] for r in runs])[np.minimum(np.searchsorted(ends, s, side="right"), len(runs) - 1)]
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (curvature[1:] + curvature[:-1]) * np.diff(s))])
    dz, dy = -np.cos(heading), np.sin(heading)
    z = pose.floor + np.concatenate([[0.0], np.cumsum(0.5 * (dz[1:] + dz[:-1]) * np.diff(s))])
    y = np.concatenate([[0.0], np.cumsum(0.5 * (dy[1:] + dy[:-1]) * np.diff(s))])
    up = np.clip((s - ends[1]) / (ends[2] - ends[1]), 0.0, 1.0)  # 0 on the floor, 1 from the head on
    sv = v * ends[-1]
    return np.interp(sv, s, y), np.interp(sv, s, z), np.interp(sv, s, up)


def surface(pose: Pose, st: np.ndarray) -> np.ndarray:
    """Points (N, 3) of a posed carpet at parameters st (N, 2): u across, v along."""
    u, v = st[:, 0], st[:, 1]
    y, z, up = profile(pose, v)
    ease = up * up * (3.0 - 2.0 * up)
    tip = np.clip((v - 0.8) / 0.2, 0.0, 1.0)
    half = (0.5 * (pose.width + (pose.head_width - pose.width) * ease) * (1.0 - TAPER * tip * tip)
            + pose.bow * np.sin(np.pi * up))
    x = (u - 0.5) * 2.0 * half
    yaw = np.radians(pose.yaw) * ease
    c, s_ = np.cos(yaw), np.sin(yaw)
    x, z = c * x + s_ * z, -s_ * x + c * z  # about the vertical through the floor run's back end (z = 0)
    return np.column_stack([x + pose.lean * ease, y, z])


def model_mesh(frame: int) -> TriMesh:
    """The crude model at a frame: the grid's st, posed points."""
    grid = grid_patch(1.0, 1.0, N_U, N_V)
    return replace(grid, points=surface(model_pose(frame), grid.st))


KEYS = {  # frame: (rise, head_turn, flap, yaw): crouched, standing, looking left, right, back
    1: (0.35, 150.0, 0.20, 0.0), 4: (0.95, 185.0, 0.30, 0.0), 7: (1.0, 190.0, 0.30, 30.0),
    10: (1.0, 190.0, 0.30, -30.0), 12: (0.95, 185.0, 0.30, -10.0),
}


def _key(frame: float, *, ease: bool = False) -> np.ndarray:
    """The keyed values at a frame, linear between keys or eased (slow in, slow out)."""
    frames = np.array(sorted(KEYS))
    values = np.array([KEYS[f] for f in frames])
    i = int(np.clip(np.searchsorted(frames, frame, side="right") - 1, 0, len(frames) - 2))
    t = np.clip((frame - frames[i]) / (frames[i + 1] - frames[i]), 0.0, 1.0)
    if ease:
        t = t * t * (3.0 - 2.0 * t)
    return values[i] + (values[i + 1] - values[i]) * t


def model_pose(frame: int) -> Pose:
    """The model's pose: the keys, linearly in between (a crude, stiff animation)."""
    rise, head_turn, flap, yaw = _key(frame)
    return Pose(floor=1.4, rise=rise, head_radius=0.32, head_turn=head_turn, flap=flap,
                lip_radius=0.24, lip_turn=170.0, yaw=yaw)


def drawn_pose(frame: int) -> Pose:
    """The animator's pose: the model's keys eased in and out (the model goes linearly) and
    pushed further, squashed while crouched and stretched as it rises, the head bent
    further, widened and leaning into the look, the sides bowed."""
    rise, head_turn, flap, yaw = _key(frame, ease=True)
    stretch = 1.0 + 0.15 * np.sin(np.pi * np.clip((frame - 1) / 5.0, 0.0, 1.0))  # up to 1.15 mid-rise
    crouch = 1.0 if frame > 2 else 0.85  # a squash before it rises
    return Pose(floor=1.45, rise=rise * stretch * crouch, head_radius=0.34 / np.sqrt(stretch * crouch),
                head_turn=head_turn + 12.0, flap=flap * 0.9, lip_radius=0.26, lip_turn=165.0,
                yaw=1.15 * yaw, lean=-0.004 * yaw, width=1.55, head_width=1.55 / np.sqrt(stretch * crouch) + 0.1,
                bow=0.06)


@dataclass(frozen=True)
class Feature:
    """One visible piece of a drawn feature curve: its label, image points and parameters."""

    label: str  # "border:u0" .. "silhouette:upper" / "silhouette:lower"
    xy: np.ndarray  # (n, 2) image points, dense along the curve
    st: np.ndarray  # (n, 2) where on the designed carpet


def _feature_curves(pose: Pose, n: int = 1200) -> list[tuple[str, np.ndarray]]:
    """The designed carpet's feature curves in parameter space: the four borders and the
    silhouette rulings, where the surface normal turns perpendicular to the eye ray (the
    first such v along each u line is the fold over the head, the second the lip's foot)."""
    t = np.linspace(0.0, 1.0, n)
    curves = [("border:u0", np.column_stack([np.zeros(n), t])), ("border:u1", np.column_stack([np.ones(n), t])),
              ("border:v0", np.column_stack([t, np.zeros(n)])), ("border:v1", np.column_stack([t, np.ones(n)]))]
    nu, nv, h = 241, 4001, 1e-4
    u, v = np.meshgrid(np.linspace(0.0, 1.0, nu), np.linspace(0.0, 1.0, nv), indexing="ij")
    st = np.column_stack([u.ravel(), v.ravel()])
    p = surface(pose, st)
    du = surface(pose, st + [h, 0.0]) - surface(pose, st - [h, 0.0])
    dv = surface(pose, st + [0.0, h]) - surface(pose, st - [0.0, h])
    facing = np.einsum("ij,ij->i", np.cross(du, dv), np.asarray(EYE) - p).reshape(nu, nv)
    for k, name in enumerate(("silhouette:upper", "silhouette:lower")):
        rows = []
        for i in range(nu):
            flips = np.flatnonzero(np.sign(facing[i, 1:]) != np.sign(facing[i, :-1]))
            if len(flips) > k:
                j = flips[k]
                a, b = facing[i, j], facing[i, j + 1]
                rows.append((u[i, 0], v[i, j] + (v[i, j + 1] - v[i, j]) * a / (a - b)))
        curves.append((name, np.array(rows)))
    return curves


@functools.lru_cache(maxsize=None)
def drawn_features(frame: int, *, min_length: float = 10.0) -> tuple[Feature, ...]:
    """The visible pieces of the drawn carpet's feature curves at a frame.

    The curves are analytic (:func:`_feature_curves`, projected by :func:`camera`); a
    point is hidden where the designed surface's depth map, rendered at the shot's
    resolution, holds something nearer by more than 2 % of its depth in the point's pixel
    or the pixels above and below it (a curve on the outline sees its own surface there,
    not what is behind it). Pieces shorter
    than ``min_length`` px (where a curve dips behind an edge) are dropped.
    """
    from celtex.nodes.uv_render import render_uv_image

    pose = drawn_pose(frame)
    cam = camera()
    grid = grid_patch(1.0, 1.0, 96, 480)
    depth_map = render_uv_image(replace(grid, points=surface(pose, grid.st)), cam)["Z"]
    features = []
    for label, st in _feature_curves(pose):
        xy, depth = cam.project(surface(pose, st))
        col = np.clip(xy[:, 0].astype(int), 0, WIDTH - 1)
        row = np.clip(xy[:, 1].astype(int), 0, HEIGHT - 1)
        nearest = depth_map[np.clip(row[:, None] + [-1, 0, 1], 0, HEIGHT - 1), col[:, None]].min(axis=1)
        visible = depth <= nearest * 1.02 + 1e-6
        bounds = np.flatnonzero(np.diff(visible.astype(int))) + 1
        for piece, seen in zip(np.split(np.arange(len(xy)), bounds), np.split(visible, bounds)):
            if seen[0] and np.linalg.norm(np.diff(xy[piece], axis=0), axis=1).sum() >= min_length:
                features.append(Feature(label, xy[piece], st[piece]))
    return tuple(features)


def _resample(xy: np.ndarray, spacing: float) -> np.ndarray:
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    s = np.linspace(0.0, arc[-1], max(int(arc[-1] / spacing), 2) + 1)
    return np.column_stack([np.interp(s, arc, xy[:, 0]), np.interp(s, arc, xy[:, 1])])


def _normals(xy: np.ndarray) -> np.ndarray:
    tangent = np.gradient(xy, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return np.column_stack([-tangent[:, 1], tangent[:, 0]])


def ink_lines(frame: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The inked lines of a frame: each visible feature piece resampled 0.5 px apart with
    a small low-frequency wobble off the designed curve (the pen's hand, a pixel at most)
    and a pen width that swells and thins along the stroke (2 - 3.4 px, tapering to 1.2 px
    at its ends); (centreline, width). The centrelines are the drawing's ink, the truth
    the shot's tests measure the render against."""
    rng = np.random.default_rng(frame)
    lines = []
    for feature in drawn_features(frame):
        xy = _resample(feature.xy, 0.5)
        s = np.linspace(0.0, 1.0, len(xy))
        length = 0.5 * len(xy)
        phases = rng.uniform(0, 2 * np.pi, 3)
        wobble = 0.35 * sum(np.sin(2 * np.pi * s * length / period + p) for period, p in zip((150, 80, 45), phases))
        width = 2.7 + 0.7 * np.sin(2 * np.pi * s * length / 45.0 + phases[0]) - 0.8 * (np.abs(2 * s - 1) ** 4)
        lines.append((xy + wobble[:, None] * _normals(xy), width))
    return lines


def draw_lines(lines: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Antialiased ink coverage (H, W) of polylines with a per-point pen width."""
    from scipy.spatial import cKDTree

    points = np.concatenate([xy for xy, _ in lines])
    width = np.concatenate([w for _, w in lines])
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    centres = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], axis=1)
    dist, idx = cKDTree(points).query(centres, distance_upper_bound=8.0)
    half = np.where(np.isfinite(dist), width[np.minimum(idx, len(width) - 1)] / 2.0, 0.0)
    coverage = np.clip(half + 0.5 - np.where(np.isfinite(dist), dist, 99.0), 0.0, 1.0)
    return coverage.reshape(HEIGHT, WIDTH)


def make_art(frame: int) -> np.ndarray:
    ink = draw_lines(ink_lines(frame))
    paper = np.array([0.97, 0.96, 0.92])
    pen = np.array([0.08, 0.07, 0.1])
    return paper * (1 - ink[..., None]) + pen * ink[..., None]


#: The marker pairs: (pair name, model label, drawn feature label). The u borders show as
#: two pieces where the head hides the top of the rise: the piece from the front edge
#: (v = 0) and the head's side (the piece reaching farthest in v); the silhouettes are the
#: upper (over the head) and the lower (the lip's foot).
PAIRS = (("front", "border:v0", "border:v0"), ("left", "border:u0", "border:u0"),
         ("right", "border:u1", "border:u1"), ("tip", "border:v1", "border:v1"),
         ("head", "silhouette", "silhouette:upper"), ("lip", "silhouette", "silhouette:lower"),
         ("left_head", "border:u0", "border:u0"), ("right_head", "border:u1", "border:u1"))


def _polyline_length(xy: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def _length(marker) -> float:
    """A marker's image length as the warp's ``select_model_marker`` measures it."""
    return _polyline_length(marker.evaluate(np.linspace(0.0, 1.0, 256)))


def model_markers(frame: int) -> list:
    """The model markers of a frame as the graph makes them (uv_render, silhouette, fit and
    ghostbust with their defaults): what the artist sees on the model when pairing (§3d)."""
    from celtex.nodes.fit import fit_chain
    from celtex.nodes.ghostbust import ghostbust
    from celtex.nodes.mesh import border_labels
    from celtex.nodes.silhouette import find_chains
    from celtex.nodes.uv_render import render_uv_image

    mesh = model_mesh(frame)
    chains = find_chains(render_uv_image(mesh, camera()), borders=border_labels(mesh))
    return ghostbust([fit_chain(c) for c in chains if len(c.xy) >= 12])


def model_choices(frame: int) -> dict[str, tuple[str, tuple[float, float]] | None]:
    """What the artist picks on the model at a frame: per pair, the model marker selector
    (``label:index``, index by decreasing length, as ``select_model_marker`` counts) and
    the parameter range the marker covers (v for a u border, else u), so that the stroke
    traces the corresponding stretch of the drawn line; None where the pair has no marker
    of its own on this frame (a u border seen in one piece)."""
    t = np.linspace(0.0, 1.0, 256)
    markers = [(m, m.evaluate_st(t)) for m in model_markers(frame)]
    choices: dict[str, tuple[str, tuple[float, float]] | None] = {}
    for name, label, _ in PAIRS:
        same = sorted((m for m in markers if m[0].label == label), key=lambda m: -_length(m[0]))
        along = 1 if label in ("border:u0", "border:u1") else 0
        floor_piece = min(same, key=lambda m: m[1][:, 1].min()) if along else None
        if name.endswith("_head"):  # the longest piece besides the one from the front edge
            rest = [m for m in same if m is not floor_piece]
            if not rest:
                choices[name] = None
                continue
            chosen = rest[0]
        elif along:
            chosen = floor_piece
        elif label == "silhouette":
            upper, lower = sorted(same[:2], key=lambda m: np.median(m[1][:, 1]))
            chosen = upper if name == "head" else lower
        else:
            chosen = same[0]
        st = chosen[1][:, along]
        choices[name] = (f"{label}:{same.index(chosen)}", (float(st.min()), float(st.max())))
    return choices


def stroke_path(frame: int, feature_label: str, param_range: tuple[float, float]) -> np.ndarray:
    """The stretch of the drawn feature line an artist traces for one pair: its visible
    points within the model marker's parameter range, in order along the line (across any
    short stretch the drawing hides)."""
    along = 1 if feature_label in ("border:u0", "border:u1") else 0
    lo, hi = param_range
    pieces = [f for f in drawn_features(frame) if f.label == feature_label]
    inside = [f.xy[(f.st[:, along] >= lo) & (f.st[:, along] <= hi)] for f in pieces]
    return np.concatenate(inside)


def rough_stroke(frame: int, path: np.ndarray, seed: int, spacing: float = 22.0) -> np.ndarray:
    """The artist's loose trace along a path: points about ``spacing`` px apart, each 2-4 px
    off the ink to one side or the other, the ends a little short of the path's ends."""
    rng = np.random.default_rng(1000 * frame + seed)
    xy = _resample(path, 0.5)
    n = max(int(_polyline_length(xy) / spacing), 3) + 1
    keep = np.linspace(2, len(xy) - 3, n).astype(int)
    offset = rng.uniform(2.0, 4.0, n) * rng.choice([-1.0, 1.0], n)
    return xy[keep] + offset[:, None] * _normals(xy)[keep]


def make_texture(width: int = 256, height: int = 640) -> np.ndarray:
    """A hand-knotted-looking rug: a madder-red field with a central medallion of indigo,
    ivory and gold lozenges, corner spandrels, an indigo main border with a running zigzag
    between ivory guard stripes, ivory spots down the field, all edges slightly uneven, the
    colours abrashed (banded unevenly, as hand-dyed wool is) and the knots showing as a
    fine four-pixel weave. u runs across (image x), v along (image row 0 is v = 1)."""
    rng = np.random.default_rng(11)
    v, u = np.mgrid[0:height, 0:width] / np.array([height, width])[:, None, None]
    v = 1.0 - v
    x, y = u * 0.4, v  # rug units: 0.4 wide, 1 long
    jitter = 0.003 * np.sin(2 * np.pi * (y * 23 + rng.uniform())) + 0.002 * np.sin(2 * np.pi * (x * 31 + rng.uniform()))
    edge = np.minimum(np.minimum(x, 0.4 - x), np.minimum(y, 1 - y)) + jitter  # distance to the rug's edge
    red, indigo, ivory, gold, green = (np.array(c) for c in ([0.62, 0.1, 0.09], [0.09, 0.13, 0.35],
                                                            [0.93, 0.88, 0.74], [0.85, 0.63, 0.2], [0.2, 0.38, 0.28]))
    tex = np.broadcast_to(red, (height, width, 3)).copy()
    border = (edge > 0.012) & (edge < 0.052)
    tex[border] = indigo
    along = np.where(np.minimum(x, 0.4 - x) < np.minimum(y, 1 - y), y, x)  # position along the border
    zigzag = np.abs(((along * 40) % 1.0) - 0.5) * 0.028 + 0.019
    tex[border & (np.abs(edge - zigzag - 0.006) < 0.004)] = gold
    tex[(edge < 0.012) | ((edge > 0.052) & (edge < 0.06))] = ivory
    tex[(edge > 0.003) & (edge < 0.007)] = red
    cx, cy = x - 0.2 + jitter, y - 0.5 + jitter
    lozenge = np.abs(cx) / 0.16 + np.abs(cy) / 0.3  # the medallion's diamond "radius"
    rings = ((lozenge < 1.0, indigo), (lozenge < 0.82, ivory), (lozenge < 0.74, red), (lozenge < 0.5, gold),
             (lozenge < 0.42, indigo), (lozenge < 0.2, ivory), (lozenge < 0.12, green))
    for mask, colour in rings:
        tex[mask] = colour
    tex[(np.abs(lozenge - 0.62) < 0.02) & ((np.arctan2(cy, cx) * 8 / np.pi) % 1 < 0.5)] = gold  # a beaded ring
    for sx in (0.08, 0.32):
        for sy in (0.1, 0.9):
            corner = np.abs(x - sx + jitter) / 0.05 + np.abs(y - sy + jitter) / 0.07
            tex[corner < 1.0] = indigo
            tex[corner < 0.55] = gold
    for fy in np.linspace(0.16, 0.84, 7):  # ivory spots down both sides of the field
        for fx in (0.085, 0.315):
            spot = np.hypot(x - fx, (y - fy) * 0.6)
            tex[(spot < 0.012) & (lozenge > 1.0)] = ivory
    abrash = 1.0 + 0.06 * np.sin(2 * np.pi * (v * 5.3 + 0.4 * np.sin(v * 17)))[..., None]
    knots = 1.0 + 0.05 * (np.sin(np.pi * u * width / 2.0) * np.sin(np.pi * v * height / 2.0))[..., None] ** 2
    return np.clip(tex * abrash * knots, 0.0, 1.0)


def make_plate() -> np.ndarray:
    """A hall at the foot of a staircase, painted flat: a warm wall with a wainscot, a plank
    floor receding, and the stairs climbing up the left behind the carpet."""
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH] / np.array([HEIGHT, WIDTH])[:, None, None]
    plate = np.empty((HEIGHT, WIDTH, 3))
    plate[:] = [0.86, 0.78, 0.6]  # the wall
    plate[(yy > 0.5) & (yy < 0.6)] = [0.55, 0.36, 0.22]  # the wainscot
    plate[(yy > 0.5) & (yy < 0.51)] = [0.4, 0.25, 0.15]
    floor = yy > 0.6
    plank = ((xx - 0.5) / np.maximum(yy - 0.45, 0.01) * 6.0) % 1.0 < 0.06  # boards converging on the far wall
    plate[floor] = [0.66, 0.5, 0.33]
    plate[floor & plank] = [0.5, 0.36, 0.22]
    for k in range(7):  # the stairs, each step a tread and a riser, climbing up to the left
        x1 = 0.30 - 0.035 * k
        top = 0.6 - 0.085 * (k + 1)
        riser = (yy > top) & (yy < top + 0.085) & (xx < x1)
        plate[riser] = [0.48, 0.3, 0.2] if k % 2 else [0.52, 0.33, 0.22]
        plate[(yy > top) & (yy < top + 0.012) & (xx < x1 + 0.01)] = [0.35, 0.2, 0.12]  # the nosing
    plate[(xx > 0.31) & (xx < 0.325) & (yy > 0.22) & (yy < 0.6)] = [0.3, 0.17, 0.1]  # the newel post
    return plate


def write_layers() -> None:
    """model.usda (time-sampled points), camera.usda and markers.usda (strokes and pairs)."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    from celtex.graph.provenance import stamp_layer
    from celtex.nodes.mesh import write_usd_mesh
    from celtex.nodes.markers_layer import define_pair, define_stroke, set_stroke_points

    model = Usd.Stage.CreateNew(str(HERE / "model.usda"))
    UsdGeom.Xform.Define(model, "/Model")
    geom = write_usd_mesh(model, "/Model/Mesh", model_mesh(FRAMES[0]))
    points, extent = geom.GetPointsAttr(), geom.GetExtentAttr()
    points.Clear()
    extent.Clear()
    for f in FRAMES:
        p = model_mesh(f).source_points()
        points.Set(Vt.Vec3fArray.FromNumpy(p.astype(np.float32)), f)
        extent.Set(Vt.Vec3fArray.FromNumpy(np.stack([p.min(0), p.max(0)]).astype(np.float32)), f)
    stamp_layer(model.GetRootLayer(), "Model")
    model.GetRootLayer().Save()

    camera_stage = Usd.Stage.CreateNew(str(HERE / "camera.usda"))
    cam = UsdGeom.Camera.Define(camera_stage, "/Camera")
    aperture = 24.0
    cam.CreateVerticalApertureAttr(aperture)
    cam.CreateHorizontalApertureAttr(aperture * WIDTH / HEIGHT)
    cam.CreateFocalLengthAttr(aperture / 2.0 / np.tan(np.radians(VERTICAL_FOV) / 2.0))
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    c2w = np.linalg.inv(camera().world_to_camera)
    cam.AddTransformOp().Set(Gf.Matrix4d(c2w.T.tolist()))  # USD matrices act on row vectors
    stamp_layer(camera_stage.GetRootLayer(), "Camera")
    camera_stage.GetRootLayer().Save()

    markers = Usd.Stage.CreateNew(str(HERE / "markers.usda"))
    markers.SetInterpolationType(Usd.InterpolationTypeHeld)
    UsdGeom.Scope.Define(markers, "/Markers")
    choices = {f: model_choices(f) for f in FRAMES}
    for k, (name, _, feature_label) in enumerate(PAIRS):
        stroke = define_stroke(markers, f"/Markers/Strokes/{name}", closed=False)
        pair = define_pair(markers, f"/Markers/Pairs/{name}", drawing=f"/Markers/Strokes/{name}")
        selector = pair.GetAttribute("celtex:model")  # time-sampled: which piece is the feature
        active = pair.CreateAttribute("celtex:active", Sdf.ValueTypeNames.Bool)
        for f in FRAMES:
            choice = choices[f][name]
            if choice is not None and _polyline_length(stroke_path(f, feature_label, choice[1])) < 20.0:
                choice = None  # the drawing shows too little of it to trace
            active.Set(choice is not None, f)
            if choice is None:  # held from the frame before: no stroke, the pair is off
                set_stroke_points(stroke, f, [])
                continue
            chosen, param_range = choice
            set_stroke_points(stroke, f, rough_stroke(f, stroke_path(f, feature_label, param_range), seed=k))
            selector.Set(chosen, f)
    stamp_layer(markers.GetRootLayer(), "Markers")
    markers.GetRootLayer().Save()


def main() -> None:
    from celtex.nodes.imageio import write_png8

    (HERE / "art").mkdir(exist_ok=True)
    for f in FRAMES:
        write_png8(HERE / "art" / f"{f:04d}.png", make_art(f))
    write_png8(HERE / "texture.png", make_texture())
    write_png8(HERE / "plate.png", make_plate())
    write_layers()
    print(f"wrote the carpet shot's drawings, texture, plate and layers in {HERE}")


if __name__ == "__main__":
    main()
