"""The warp made exact at the markers (nodes/warp_exact.py, issue 13): every sample of every
marker hit, the surface kept the right way round, the correction local and bounded; and on
the sample shots, the rendered outline on the drawn one with extra markers added.

The scenes are tests/warp_fixtures.py's (the ball squashed, the carpet bent, whose drawings
are known maps of the model's projection), with §6.3 extra markers and marker points drawn
where those maps put them; the sample shots' truths are their own designs
(tests/outline_shots.py).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from celtex.graph.shot import load_shot
from celtex.nodes.warp import WarpNode
from celtex.nodes.warp_equations import (
    MarkerPointSamples, marker_surface_distances, warp_mesh_points, warp_screen_points,
)
from celtex.nodes.warp_exact import marker_lengths, residual_field

from warp_fixtures import (
    BALL_EYE, CARPET_EYE, DENSE, Curve, ball_camera, ball_mesh, bend, carpet, carpet_camera, carpet_curves,
    carpet_mesh, distance_to_polyline, marker_pair, sphere_silhouette, squash,
)

BALL_ST = dict(st_periodic=(True, False))
DATA = Path(__file__).resolve().parent / "data"


def st_line(a, b) -> np.ndarray:
    s = np.linspace(0.0, 1.0, DENSE)[:, None]
    return np.asarray(a, float) + s * (np.asarray(b, float) - np.asarray(a, float))


def carpet_extras(count: int) -> list[Curve]:
    """Extra markers on the bent carpet, apart from one another (lines of st)."""
    ends = (((0.3, 0.2), (0.3, 0.8)), ((0.7, 0.2), (0.7, 0.8)), ((0.4, 0.5), (0.6, 0.55)))[:count]
    return [Curve(f"extra {k}", carpet(*st_line(a, b).T), st_line(a, b)) for k, (a, b) in enumerate(ends)]


def ball_scene():
    camera, mesh = ball_camera(), ball_mesh()
    curves = [(sphere_silhouette(BALL_EYE), squash(camera))]
    return camera, mesh, BALL_EYE, [marker_pair(c, camera, d, **BALL_ST) for c, d in curves], curves


def carpet_scene(extras: int = 0, pins: int = 0):
    """The bent carpet with ``extras`` extra markers and ``pins`` marker points, all drawn
    where the bend puts them."""
    camera, mesh = carpet_camera(), carpet_mesh()
    drawing = lambda xy: bend(xy, camera)  # noqa: E731
    curves = [(c, drawing) for c in carpet_curves() + carpet_extras(extras)]
    pairs = [marker_pair(c, camera, d) for c, d in curves]
    for i, st in enumerate([(0.5, 0.35), (0.2, 0.65)][:pins]):
        P = carpet(*np.array(st))
        xy = camera.project(P[None])[0]
        pairs.append(MarkerPointSamples(f"pin {i}", model_xy=xy[0], model_P=P, drawing_xy=drawing(xy)[0]))
    return camera, mesh, CARPET_EYE, pairs, curves


def samples_of(pairs):
    points = [p for p in pairs]
    return (np.concatenate([np.atleast_2d(p.model_xy) for p in points]),
            np.concatenate([np.atleast_2d(p.model_P) for p in points]),
            np.concatenate([np.atleast_2d(p.drawing_xy) for p in points]))


# --- every sample hit -------------------------------------------------------------------------

@pytest.mark.parametrize("scene", ["ball", "carpet", "carpet + 3 extra + 2 points"])
@pytest.mark.parametrize("distance", ["world", "surface", "screen"])
def test_every_marker_sample_is_hit_whatever_the_number_of_pairs(scene, distance):
    camera, mesh, _, pairs, _ = ball_scene() if scene == "ball" else carpet_scene(*((3, 2) if "extra" in scene else ()))
    model_xy, model_P, drawing_xy = samples_of(pairs)
    options = dict(distance=distance, reference_length=mesh.diagonal)
    if distance == "surface":  # the samples themselves as the points, with their distances
        options["surface_distances"] = _sample_surface_distances(mesh, pairs)
    misses = {exact: np.linalg.norm(warp_screen_points(model_xy, model_P, pairs, exact=exact, **options) - drawing_xy,
                                    axis=1).max() for exact in (False, True)}
    print(f"{scene}, {distance}: eq. (4) misses by {misses[False]:.3f} px, the exact warp by {misses[True]:.1e} px")
    assert misses[True] < 1e-3  # measured at most 7.2e-5 px (screen distance), 6.1e-7 px (world); target 0.1
    if (scene, distance) != ("ball", "screen"):  # there eq. (4) alone hits too (4e-5 px): the squash is 2-D
        assert misses[False] > 0.3  # measured 0.32 .. 1.6 px: the paper's form does miss


def _sample_surface_distances(mesh, pairs):
    """Surface distances from every sample to every sample, on the scene's mesh (the points
    evaluated are the samples themselves)."""
    from celtex.nodes.surface_distance import SurfaceDistances

    every = marker_surface_distances(mesh.points, mesh.triangles, pairs, spacing=0.0)
    return SurfaceDistances(to_vertices=every.between_sources, between_sources=every.between_sources)


@pytest.mark.parametrize("extras", [0, 3])
def test_the_model_markers_land_on_the_drawing_markers_between_samples_too(extras):
    """Dense points along each model marker (2001 a curve, not the 256 samples) warped: their
    distance to the drawing marker."""
    camera, mesh, _, pairs, curves = carpet_scene(extras)
    xys = [camera.project(curve.P)[0] for curve, _ in curves]
    ends = np.cumsum([len(xy) for xy in xys])[:-1]
    errors = {}
    for exact in (False, True):  # every curve's points in one call: each call solves the correction again
        warped = np.split(warp_screen_points(np.concatenate(xys), np.concatenate([c.P for c, _ in curves]), pairs,
                                             reference_length=mesh.diagonal, exact=exact), ends)
        errors[exact] = max(distance_to_polyline(q, drawing(xy), curve.closed)[20:-20].max()
                            for q, xy, (curve, drawing) in zip(warped, xys, curves))
    print(f"{extras} extra: farthest dense point from its drawing marker, eq. (4) {errors[False]:.3f} px, "
          f"exact {errors[True]:.3f} px")
    assert errors[True] < 0.1  # measured 0.048 (0 extra), 0.066 (3 extra): the 0.1 px target
    assert errors[False] > 0.5  # measured 0.72, 1.20


# --- the surface kept whole -------------------------------------------------------------------

def _flips(camera, mesh, warped_xy, eye, min_angle_deg=1.0) -> tuple[int, int]:
    """As tests/test_warp.py counts them: triangles facing the camera by more than
    ``min_angle_deg`` and how many of those the warp turns over on screen. Triangles with no
    area on screen to begin with (below 1e-6 px²: the fixture sphere's pole rows repeat the
    pole point, to rounding, so a triangle of two pole copies has a normal of rounding noise
    and an orientation of none) are not counted."""
    tri, p = mesh.triangles, mesh.points
    normal = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    view = np.asarray(eye) - p[tri].mean(axis=1)
    norms = np.linalg.norm(normal, axis=1) * np.linalg.norm(view, axis=1)

    def signed_area(xy):
        e1, e2 = xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 0]]
        return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]

    before = signed_area(camera.project(p)[0])
    facing = (np.einsum("ij,ij->i", normal, view) > np.sin(np.radians(min_angle_deg)) * norms) & (np.abs(before) > 1e-6)
    return int(facing.sum()), int(np.sum(facing & (np.sign(before) != np.sign(signed_area(warped_xy)))))


@pytest.mark.parametrize("adjust", [False, True])
def test_the_exact_warp_turns_no_front_facing_triangle_over(adjust):
    for camera, mesh, eye, pairs, _ in (ball_scene(), carpet_scene(), carpet_scene(3, 2)):
        warped = warp_mesh_points(mesh.points, camera, pairs, ordinate_adjustment=adjust, exact=True)
        front, flips = _flips(camera, mesh, camera.project(warped)[0], eye)
        assert front > 500 and flips == 0  # measured 0 on all three scenes (eq. (4) alone: 0 too)


def test_depth_is_kept_by_the_exact_warp():
    camera, mesh, _, pairs, _ = carpet_scene(3, 2)
    warped = warp_mesh_points(mesh.points, camera, pairs, exact=True)
    xy, depth = camera.project(mesh.points)
    warped_xy, warped_depth = camera.project(warped)
    np.testing.assert_allclose(warped_depth, depth, rtol=1e-6)
    paper = camera.project(warp_mesh_points(mesh.points, camera, pairs))[0]
    assert np.abs(warped_xy - paper).max() > 0.5  # the exact stage did move the vertices (measured 1.3 px)


# --- the second stage on its own: local, bounded, analytic --------------------------------------

def test_a_marker_point_s_correction_follows_the_weight_in_closed_form():
    """One marker point with residual r at the origin, ρ = 1: δ(P) = r a / (1 + a) with
    a = (1/d² − 1)² inside the unit ball, 0 outside; r itself at the point."""
    r = np.array([[3.0, -2.0]])
    d = np.array([0.0, 0.1, 0.5, 0.9, 0.999, 1.0, 1.5])
    points = np.column_stack([d, np.zeros_like(d), np.zeros_like(d)])
    delta = residual_field(points, np.zeros((1, 3)), r, np.array([np.nan]), radius=1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(d < 1, (1 / np.square(d) - 1) ** 2, 0.0)
        expected = np.where(d[:, None] == 0, r, r * (a / (1 + a))[:, None])
    # float32 weights: 5e-5 relative where φ is small near the edge of the support (1.7e-7 px)
    np.testing.assert_allclose(delta, expected, rtol=1e-4, atol=1e-6)
    assert np.all(delta[d >= 1] == 0.0)


def test_the_correction_is_local_and_never_larger_than_the_largest_residual():
    """An extra marker alone, drawn 6 px aside of where the bend puts it: beyond ρ of it no
    vertex moves from eq. (4); nowhere does one move by more than the largest residual."""
    camera, mesh = carpet_camera(), carpet_mesh()
    (curve,) = carpet_extras(1)
    pairs = [marker_pair(curve, camera, lambda xy: bend(xy, camera) + [6.0, 0.0])]
    xy = camera.project(mesh.points)[0]
    length, rho = mesh.diagonal, 0.1
    q4 = warp_screen_points(xy, mesh.points, pairs, reference_length=length)
    q = warp_screen_points(xy, mesh.points, pairs, reference_length=length, exact=True, exact_radius=rho)
    model_xy, model_P, drawing_xy = samples_of(pairs)
    residual = np.linalg.norm(drawing_xy - warp_screen_points(model_xy, model_P, pairs, reference_length=length),
                              axis=1)
    far = np.min(np.linalg.norm(mesh.points[:, None] - model_P[None], axis=2), axis=1) >= rho * length
    moved = np.linalg.norm(q - q4, axis=1)
    print(f"largest residual {residual.max():.2f} px; vertices moved at most {moved.max():.2f} px; "
          f"{far.sum()} vertices beyond ρ")
    assert far.sum() > 500 and np.all(moved[far] == 0.0)
    assert moved.max() <= residual.max() * (1 + 1e-6) and moved.max() > 0.5 * residual.max()


def test_marker_lengths_are_the_model_marker_each_sample_stands_for():
    camera = carpet_camera()
    border = marker_pair(carpet_curves()[2], camera, lambda xy: xy)        # open: v = 0, u from 0 to 1
    ring = marker_pair(sphere_silhouette(BALL_EYE), ball_camera(), lambda xy: xy, **BALL_ST)  # closed
    pin = MarkerPointSamples("pin", model_xy=(1.0, 2.0), model_P=(0.0, 0.0, 0.0), drawing_xy=(1.0, 2.0))
    lengths = marker_lengths([border, ring, pin])
    k = len(border.model_P)
    np.testing.assert_allclose(lengths[:k].sum(), np.linalg.norm(np.diff(border.model_P, axis=0), axis=1).sum())
    closed = np.vstack([ring.model_P, ring.model_P[:1]])
    np.testing.assert_allclose(lengths[k:-1].sum(), np.linalg.norm(np.diff(closed, axis=0), axis=1).sum())
    assert np.isnan(lengths[-1])


# --- the node ---------------------------------------------------------------------------------

def test_the_node_is_exact_by_default_and_a_shot_written_for_warp_v1_keeps_the_paper_s_form(tmp_path):
    assert WarpNode.version == 3 and WarpNode.param("exact").default is True
    old = tmp_path / "old"
    shutil.copytree(DATA / "shot_celtex_0_1", old)  # written by celtex 0.1: warp v1
    shot = load_shot(old / "shot.usda")
    warp = shot.nodes["/Graph/Warp"]
    assert shot.param_value(warp, WarpNode.param("exact"), 1) is False
    assert any("/Graph/Warp (warp) v1 -> v3" in str(n) for n in shot.upgrades)
    from sample_shots import copy_sample_shot

    ball = load_shot(copy_sample_shot("ball", tmp_path))
    assert ball.param_value(ball.nodes["/Graph/Warp"], WarpNode.param("exact"), 1) is True
    assert not ball.upgrades


# --- the sample shots: the rendered outline on the drawn one ------------------------------------

@pytest.fixture(scope="module")
def outline_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("outline-cache")


@pytest.mark.parametrize("name, frame, extras, bound", [
    ("ball", 1, 0, 0.5),    # measured 0.160 (eq. (4) alone: 0.168)
    ("ball", 1, 1, 0.5),    # measured 0.393 (0.541)
    ("carpet", 7, 0, 0.5),  # measured 0.432 (0.940)
    ("carpet", 7, 1, 0.5),  # measured 0.435 (0.925)
    ("carpet", 7, 3, 0.5),  # measured 0.439 (0.949)
])
def test_the_rendered_outline_lies_on_the_drawn_one_with_extra_markers(name, frame, extras, bound, outline_cache,
                                                                      tmp_path):
    """The layer's alpha = 0.5 contour against the drawn ink (mean px), with §6.3 extra
    markers drawn from the shot's design, and every marker sample of the frame hit."""
    from outline_shots import edge_distance, rendered_shot, warp_figures

    shot = rendered_shot(name, tmp_path, extras=extras, exact=True, frames=[frame], cache=outline_cache)
    edge = edge_distance(shot, name, frame)
    at_samples, _, _ = warp_figures(shot, frame, outline_cache, exact=True)
    print(f"{name} frame {frame}, {extras} extra: alpha edge {edge:.3f} px from the ink; samples hit to "
          f"{at_samples:.1e} px")
    assert edge < bound
    assert at_samples < 0.1  # measured below 1e-4


def test_with_three_extra_markers_on_the_ball_the_outline_improves_but_stays_off_the_target(outline_cache,
                                                                                             tmp_path):
    """Not yet the 0.5 px target (see nodes/warp_exact.py: eq. (4) pushes the front beside the
    silhouette outwards, and the exact stage leaves that): held where it was measured."""
    from outline_shots import edge_distance, rendered_shot

    edges = {exact: edge_distance(rendered_shot("ball", tmp_path / str(exact), extras=3, exact=exact, frames=[1],
                                                cache=outline_cache), "ball", 1) for exact in (False, True)}
    print(f"ball frame 1, 3 extra: alpha edge {edges[False]:.3f} px (eq. (4)), {edges[True]:.3f} px (exact)")
    assert edges[True] < 0.9  # measured 0.86
    assert edges[True] < 0.8 * edges[False]  # measured 1.33 for eq. (4) alone
