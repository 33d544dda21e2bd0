"""The ball and carpet sample shots with §6.3 extra markers added from their own designs,
rendered up to the textured layer, and that layer's alpha = 0.5 edge measured against the
drawn outline (tests/test_warp_exact.py, bench/bench_warp_exact_shots.py).

An extra marker is a pair of a curve in st on the model and a stroke on the drawing. Its
stroke is drawn where the shot's design puts that curve, so the truth is known:

- **carpet**: the drawn carpet is a designed surface (``make_shot.surface(drawn_pose(f), st)``)
  with the model's st, so a curve in st is drawn exactly where the camera sees it on that
  surface. The curves lie on the floor run, seen on every frame in both the model and the
  drawing, at least 12 px from any ink line (so the trace keeps them as drawn, §4.4).
- **ball**: the drawn ball is the model's projected disc mapped onto the drawn ellipse
  (``make_shot.bounce``: centre, squash sx, sy; the outline is that map of the silhouette,
  plus the pen's wobble). Each extra marker is a chord of the disc, at least 0.4 of the
  radius inside the outline: on the model, the st under that chord's screen points on the
  sphere as posed at the frame (so it is time-sampled: the ball rolls); on the drawing, the
  map of the chord.

The renders go through the real graph (the CLI with a shared cache), stopping at the Render
node: the copy's only output is the Render layer.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt
from scipy.spatial import cKDTree

from sample_shots import copy_sample_shot, load_design
from test_ball_shot import alpha_edge

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import make_plan
from celtex.graph.shot import load_shot
from celtex.nodes.camera import camera_from_usd
from celtex.nodes.imageio import read_image
from celtex.nodes.mesh import mesh_from_usd
from celtex.nodes.markers_layer import define_pair, define_stroke, read_marker_layer, read_pairs, set_stroke_points
from celtex.nodes.warp_equations import MarkerPairSamples, warp_screen_points
from celtex.nodes.warp_pairs import frame_markers

BALL = load_design("ball")
CARPET = load_design("carpet")

#: The carpet's extra markers: segments in st on the floor run (v < 0.29 is seen on every
#: frame), apart from one another.
CARPET_EXTRAS = (((0.5, 0.08), (0.5, 0.25)), ((0.15, 0.16), (0.38, 0.16)), ((0.62, 0.16), (0.85, 0.16)))
#: The ball's: chords of the unit disc, (a, b) from one end to the other (b down, as image y).
BALL_EXTRAS = (((-0.45, -0.3), (0.45, -0.3)), ((0.3, -0.05), (0.3, 0.5)), ((-0.5, 0.25), (-0.05, 0.45)))


@dataclass(frozen=True)
class Extra:
    """One extra marker: per frame, its st polyline on the model and its drawn polyline."""

    name: str
    st: dict[int, np.ndarray]
    drawn: dict[int, np.ndarray]


def _dense(a, b, n: int = 60) -> np.ndarray:
    return np.asarray(a, float) + np.linspace(0.0, 1.0, n)[:, None] * (np.asarray(b, float) - np.asarray(a, float))


def carpet_extras(count: int, frames) -> list[Extra]:
    camera = CARPET.camera()
    extras = []
    for k, (a, b) in enumerate(CARPET_EXTRAS[:count]):
        st = _dense(a, b)
        drawn = {f: camera.project(CARPET.surface(CARPET.drawn_pose(f), st))[0] for f in frames}
        extras.append(Extra(f"extra{k}", {f: st for f in frames}, drawn))
    return extras


def ball_extras(shot: Path, count: int, frames) -> list[Extra]:
    """The ball's chords, lifted onto the sphere as the model poses it at each frame."""
    stage = load_shot(shot).stage
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Model/Mesh"))
    radius = float(np.linalg.norm(np.asarray(mesh.GetPointsAttr().Get(), float), axis=1).max())
    extras = [Extra(f"extra{k}", {}, {}) for k in range(count)]
    for f in frames:
        camera = camera_from_usd(stage.GetPrimAtPath("/Camera"), Usd.TimeCode(f), BALL.WIDTH, BALL.HEIGHT)
        to_world = np.array(mesh.ComputeLocalToWorldTransform(Usd.TimeCode(f)))  # row vectors
        centre = to_world[3, :3]
        model_centre = camera.project(centre[None])[0][0]
        x, y, sx, sy = BALL.bounce(f)
        for extra, (a, b) in zip(extras, BALL_EXTRAS[:count]):
            disc = _dense(a, b)
            xy = model_centre + BALL.RADIUS_PX * disc
            near, far = camera.unproject(xy, np.full(len(xy), 1.0)), camera.unproject(xy, np.full(len(xy), 2.0))
            ray = (far - near) / np.linalg.norm(far - near, axis=1, keepdims=True)
            along = np.einsum("ij,ij->i", centre - near, ray)
            closest = near + along[:, None] * ray
            hit = closest - np.sqrt(radius ** 2 - np.sum((closest - centre) ** 2, axis=1))[:, None] * ray
            local = (np.column_stack([hit, np.ones(len(hit))]) @ np.linalg.inv(to_world))[:, :3]
            u = np.arctan2(local[:, 0], local[:, 2]) / (2 * np.pi) % 1.0   # mesh.uv_sphere's st
            v = np.arccos(np.clip(-local[:, 1] / radius, -1, 1)) / np.pi
            extra.st[f] = np.column_stack([np.unwrap(u, period=1.0), v])
            extra.drawn[f] = np.array([x, y]) + BALL.RADIUS_PX * disc * [sx, sy]
    return extras


def add_extra_markers(shot: Path, extras: list[Extra]) -> None:
    """Author the extra markers in the copy's markers layer: each an st curve under its pair
    (time-sampled) and a stroke under /Markers/Strokes, drawn on every frame it has."""
    markers = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    for extra in extras:
        stroke = define_stroke(markers, f"/Markers/Strokes/{extra.name}", closed=False)
        define_pair(markers, f"/Markers/Pairs/{extra.name}", model="st:curve", drawing=f"/Markers/Strokes/{extra.name}")
        curve = UsdGeom.BasisCurves.Define(markers, f"/Markers/Pairs/{extra.name}/curve")
        curve.CreateTypeAttr(UsdGeom.Tokens.linear)
        points = curve.CreatePointsAttr()
        curve.CreateCurveVertexCountsAttr(Vt.IntArray([len(next(iter(extra.st.values())))]))
        for f, st in extra.st.items():
            points.Set(Vt.Vec3fArray.FromNumpy(np.column_stack([st, np.zeros(len(st))]).astype(np.float32)), f)
            set_stroke_points(stroke, f, extra.drawn[f])
    markers.GetRootLayer().Save()


def render_only_the_layer(shot: Path, *, exact: bool) -> None:
    """Make the copy's one output the Render node's layer, and set the warp's ``exact``."""
    layer = Sdf.Layer.FindOrOpen(str(shot))
    stage = Usd.Stage.Open(layer)
    for name in ("Preview", "ContactSheet"):
        stage.RemovePrim(f"/Shot/{name}")
    stage.GetPrimAtPath("/Shot/Frame").GetRelationship("source").SetTargets([Sdf.Path("/Graph/Render.outputs:beauty")])
    stage.GetPrimAtPath("/Shot/Frame").GetAttribute("path").Set("render/layer.####.exr")
    stage.OverridePrim("/Graph/Warp").CreateAttribute("inputs:exact", Sdf.ValueTypeNames.Bool).Set(exact)
    layer.Save()


def rendered_shot(name: str, dest: Path, *, extras: int, exact: bool, frames, cache: Path) -> Path:
    """A copy of sample shot ``name`` with ``extras`` extra markers, rendered up to the layer on
    ``frames`` (through the CLI, with ``cache`` shared between copies); its shot layer."""
    shot = copy_sample_shot(name, dest)
    markers = carpet_extras(extras, frames) if name == "carpet" else ball_extras(shot, extras, frames)
    add_extra_markers(shot, markers)
    render_only_the_layer(shot, exact=exact)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        code = main(["render", str(shot), "--frames", ",".join(map(str, frames)), "--quiet", "--cache", str(cache)])
    if code != 0:
        raise RuntimeError(f"rendering {shot} failed:\n{out.getvalue()}")
    return shot


def drawn_outline(name: str, frame: int) -> np.ndarray:
    """The ink centrelines of a frame's drawing (the design's, not the code's)."""
    if name == "ball":
        return BALL.outline(frame, n=4000)
    return np.concatenate([xy for xy, _ in CARPET.ink_lines(frame)])


def edge_distance(shot: Path, name: str, frame: int) -> float:
    """Mean distance (px) from the rendered layer's alpha = 0.5 contour to the drawn ink."""
    alpha = read_image(shot.parent / "render" / f"layer.{frame:04d}.exr").channel("A")
    return float(cKDTree(drawn_outline(name, frame)).query(alpha_edge(alpha))[0].mean())


def ink_distance(name: str, extras: list[Extra]) -> float:
    """The nearest any extra marker's drawn stroke comes to the ink, px (the trace snaps
    strokes within 7 px of ink onto it)."""
    return min(float(cKDTree(drawn_outline(name, f)).query(e.drawn[f])[0].min()) for e in extras for f in e.drawn)


def warp_figures(shot: Path, frame: int, cache: Path, *, exact: bool) -> tuple[float, float, int]:
    """How the warp meets the markers on a rendered frame: (the largest distance, px, from a
    warped model-marker sample to its drawing-marker sample, but for samples two pairs share;
    the largest distance from the
    model markers' points halfway between samples, warped, to their drawing markers; the
    front-facing triangles the warp turns over, counted as :func:`flipped_triangles`). The
    markers are the frame's, read from the cache as the warp node reads them."""
    loaded = load_shot(shot)
    store = Cache(cache)
    keys = make_plan(loaded, [frame], store).keys[frame]
    layer = lambda node, output: store.lookup(loaded.nodes[node].type.name, keys[node]).files[output]  # noqa: E731
    model_markers, periodic = read_marker_layer(layer("/Graph/Ghostbust", "markers"))
    drawing = {m.label: m for m in read_marker_layer(layer("/Graph/FitDrawing", "markers"))[0]}
    stage = loaded.stage
    mesh = mesh_from_usd(stage.GetPrimAtPath("/Model/Mesh"), frame)
    camera = camera_from_usd(stage.GetPrimAtPath("/Camera"), Usd.TimeCode(frame), *loaded.resolution)
    specs = read_pairs(stage, "/Markers/Pairs", frame)
    pairs = frame_markers(stage, specs, "/Markers/Pairs", frame, model_markers=model_markers, drawing_markers=drawing,
                          mesh=mesh, camera=camera, samples=256, periodic=periodic)
    length = float(np.linalg.norm(np.ptp(mesh.points, axis=0)))
    samples = [p for p in pairs if isinstance(p, MarkerPairSamples)]
    xy = camera.project(mesh.points)[0]
    # every point asked about is warped in one call (the warp is pointwise for a given
    # reference length, and each call solves the exact stage's correction again): each
    # pair's samples, the model markers' own points halfway between them, the mesh's vertices
    mids = [(0.5 * (p.model_xy[1:] + p.model_xy[:-1]), 0.5 * (p.model_P[1:] + p.model_P[:-1])) for p in samples]
    queries = [(p.model_xy, p.model_P) for p in samples] + mids + [(xy, mesh.points)]
    warped = np.split(warp_screen_points(np.concatenate([q[0] for q in queries]), np.concatenate([q[1] for q in queries]),
                                         pairs, reference_length=length, exact=exact),
                      np.cumsum([len(q[0]) for q in queries])[:-1])
    at_pairs, at_mids, at_vertices = warped[:len(samples)], warped[len(samples):-1], warped[-1]
    # samples that two pairs share (a silhouette ending on a border) are no target when their
    # drawings disagree: the node says so (warp_exact.conflicts), and they are left out here
    shared = cKDTree(np.concatenate([p.model_P for p in samples]))
    at_samples, along = 0.0, 0.0
    for pair, q, q_mid in zip(samples, at_pairs, at_mids):
        alone = np.array([len(n) == 1 for n in shared.query_ball_point(pair.model_P, 1e-6 * 0.25 * length)])
        at_samples = max(at_samples, float(np.linalg.norm(q - pair.drawing_xy, axis=1)[alone].max()))
        dense = np.vstack([pair.drawing_xy, pair.drawing_xy[:1]]) if pair.closed else pair.drawing_xy
        along = max(along, float(cKDTree(_densified(dense)).query(q_mid)[0].max()))
    flips = flipped_triangles(mesh.points, mesh.triangles, xy, at_vertices, camera.camera_to_world[:3, 3])
    return at_samples, along, flips


def flipped_triangles(points, triangles, before_xy, after_xy, eye, *, min_angle_deg: float = 1.0) -> int:
    """Triangles facing the eye by more than ``min_angle_deg`` whose screen orientation the
    warp reverses, but for those with no area on screen to begin with (below 1e-6 px²), as
    tests/test_warp_exact.py counts them."""
    p, tri = np.asarray(points), np.asarray(triangles)
    normal = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    view = np.asarray(eye) - p[tri].mean(axis=1)
    facing = np.einsum("ij,ij->i", normal, view) > np.sin(np.radians(min_angle_deg)) * \
        np.linalg.norm(normal, axis=1) * np.linalg.norm(view, axis=1)

    def area(xy):
        e1, e2 = xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 0]]
        return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]

    before = area(before_xy)
    return int(np.sum(facing & (np.abs(before) > 1e-6) & (np.sign(before) != np.sign(area(after_xy)))))


def _densified(polyline: np.ndarray, step: float = 0.05) -> np.ndarray:
    """Points along a polyline at most ``step`` px apart (for nearest-point distances)."""
    pieces = [polyline[:1]]
    for a, b in zip(polyline[:-1], polyline[1:]):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        pieces.append(a + np.arange(1, n + 1)[:, None] / n * (b - a))
    return np.concatenate(pieces)
