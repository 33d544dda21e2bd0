"""The depth-preserving warp (paper §5, §6.1–6.4) and surface distances, against known answers."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from celtex.nodes.camera import look_at_camera
from celtex.nodes.surface_distance import SurfaceDistances, median_edge_length, surface_distances
from celtex.nodes.warp_equations import (
    MarkerPairSamples,
    MarkerPointSamples,
    adjust_ordinates,
    coordinate_systems,
    marker_surface_distances,
    warp_mesh_points,
    warp_screen_points,
)
from celtex.nodes.warp_pairs import open_orientation, pair_samples_from_polylines

from warp_fixtures import (
    BALL_EYE,
    CARPET_EYE,
    ball_camera,
    ball_mesh,
    bend,
    carpet_camera,
    carpet_curves,
    carpet_mesh,
    distance_to_polyline,
    floor_camera,
    floor_carpet,
    floor_curves,
    grid_surface,
    hairpin,
    hairpin_camera,
    hairpin_curve,
    marker_pair,
    polyline_length,
    sphere,
    sphere_silhouette,
    sphere_st,
    squash,
)

BALL_ST = dict(st_periodic=(True, False))


@pytest.fixture(scope="module")
def ball():
    camera, mesh = ball_camera(), ball_mesh()
    silhouette = sphere_silhouette(BALL_EYE)
    drawing = squash(camera)
    return camera, mesh, silhouette, drawing, [marker_pair(silhouette, camera, drawing, **BALL_ST)]


@pytest.fixture(scope="module")
def bent_carpet():
    camera, mesh, curves = carpet_camera(), carpet_mesh(), carpet_curves()
    drawing = lambda xy: bend(xy, camera)  # noqa: E731
    return camera, mesh, curves, drawing, [marker_pair(c, camera, drawing) for c in curves]


def identity(xy):
    return xy


# --- eqs. (1)–(4) -----------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["fast", "reference"])
def test_identity_drawing_moves_no_vertex(method):
    for camera, mesh, curves, st in [(ball_camera(), ball_mesh(), [sphere_silhouette(BALL_EYE)], BALL_ST),
                                     (carpet_camera(), carpet_mesh(), carpet_curves(), {})]:
        pairs = [marker_pair(c, camera, identity, **st) for c in curves]
        xy, _ = camera.project(mesh.points)
        q = warp_screen_points(xy, mesh.points, pairs, method=method)
        assert np.abs(q - xy).max() < 1e-6


def _interpolation_error(curves, camera, drawing, pairs, diagonal, **options):
    """Per curve: distances of its warped dense points to its drawing marker / that marker's length."""
    errors = []
    for curve in curves:
        xy, _ = camera.project(curve.P)
        q = warp_screen_points(xy, curve.P, pairs, reference_length=diagonal, **options)
        d = distance_to_polyline(q, drawing(xy), curve.closed) / polyline_length(drawing(xy), curve.closed)
        if not curve.closed:  # away from the last 3 % of each end
            trim = int(0.03 * len(d))
            d = d[trim:len(d) - trim]
        errors.append(d)
    return errors


@pytest.mark.parametrize("adjust", [False, True])
def test_warped_ball_silhouette_lies_on_squashed_drawing(ball, adjust):
    camera, mesh, silhouette, drawing, pairs = ball
    (error,) = _interpolation_error([silhouette], camera, drawing, pairs, mesh.diagonal, ordinate_adjustment=adjust)
    # measured: mean 0.034 % / 0.026 %, max 0.052 % / 0.047 % (without / with §6.4)
    assert error.mean() < 1e-3 and error.max() < 5e-3
    # the squash moves the silhouette by up to 25 % of the radius: it is not trivially met
    xy, _ = camera.project(silhouette.P)
    moved = distance_to_polyline(xy, drawing(xy), True) / polyline_length(drawing(xy), True)
    assert moved.mean() > 20 * error.mean()


@pytest.mark.parametrize("adjust", [False, True])
def test_warped_carpet_markers_lie_on_bent_drawing(bent_carpet, adjust):
    camera, mesh, curves, drawing, pairs = bent_carpet
    errors = _interpolation_error(curves, camera, drawing, pairs, mesh.diagonal, ordinate_adjustment=adjust)
    for curve, error in zip(curves, errors):
        # measured, over the six markers: mean at most 0.057 % / 0.074 % (without / with §6.4),
        # max at most 0.16 % / 0.18 % of the drawing marker's length
        assert error.mean() < 1e-3, curve.name
        assert error.max() < 5e-3, curve.name
    xy, _ = camera.project(curves[0].P)
    assert np.abs(drawing(xy) - xy).max() > 15.0  # the bend moves the border by > 15 px


def test_depth_is_preserved_and_screen_points_are_warped(ball):
    camera, mesh, _, _, pairs = ball
    warped = warp_mesh_points(mesh.points, camera, pairs)
    xy, depth = camera.project(mesh.points)
    warped_xy, warped_depth = camera.project(warped)
    np.testing.assert_allclose(warped_depth, depth, rtol=1e-6)
    expected = warp_screen_points(xy, mesh.points, pairs)
    assert np.abs(warped_xy - expected).max() < 1e-6 * camera.width
    assert np.abs(warped_xy - xy).max() > 20.0
    # the u seam's two copies of each point (u = 0 and u = 1) move together
    seam_0, seam_1 = np.flatnonzero(mesh.st[:, 0] == 0.0), np.flatnonzero(mesh.st[:, 0] == 1.0)
    assert np.abs(warped[seam_0] - warped[seam_1]).max() < 1e-9


@pytest.mark.parametrize("distance", ["world", "screen"])
def test_the_default_reference_length_is_the_bounding_box_diagonal(bent_carpet, distance):
    """§5.1's relative distances: by default d(t) is divided by the diagonal of the points'
    bounding box, the world-axes box of the 3-D points, or for screen distance the box of
    the screen points in their own principal axes (so that it turns with the image)."""
    camera, mesh, _, _, pairs = bent_carpet
    points = mesh.points[mesh.st.sum(axis=1) < 1.0]  # a triangle of the sheet: its principal axes are oblique
    xy, _ = camera.project(points)
    if distance == "world":
        diagonal = np.linalg.norm(points.max(axis=0) - points.min(axis=0))
    else:
        centred = xy - xy.mean(axis=0)
        _, axes = np.linalg.eigh(centred.T @ centred)
        along = centred @ axes
        diagonal = np.linalg.norm(along.max(axis=0) - along.min(axis=0))
    q = warp_screen_points(xy, points, pairs, distance=distance)
    np.testing.assert_allclose(q, warp_screen_points(xy, points, pairs, distance=distance,
                                                     reference_length=diagonal), rtol=0, atol=1e-9)
    assert np.abs(q - warp_screen_points(xy, points, pairs, distance=distance,
                                         reference_length=2.0 * diagonal)).max() > 0.3  # twice as long: measured 0.84 / 0.73 px


def _similarity(scale, angle, shift):
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return lambda xy: scale * xy @ rotation.T + shift


@pytest.mark.parametrize("distance", ["world", "screen"])
def test_warp_commutes_with_screen_similarity(bent_carpet, distance):
    camera, mesh, curves, drawing, pairs = bent_carpet
    xy, _ = camera.project(mesh.points)
    q = warp_screen_points(xy, mesh.points, pairs, distance=distance)
    similarity = _similarity(1.7, 0.6, np.array([-130.0, 45.0]))
    moved_pairs = []
    for c in curves:
        model_xy, _ = camera.project(c.P)
        moved_pairs.append(pair_samples_from_polylines(c.name, similarity(model_xy), c.P, c.st,
                                                       similarity(drawing(model_xy)), samples=256))
    q_moved = warp_screen_points(similarity(xy), mesh.points, moved_pairs, distance=distance)
    extent = np.linalg.norm(np.ptp(similarity(q), axis=0))
    assert np.abs(q_moved - similarity(q)).max() < 1e-6 * extent
    assert np.abs(q - xy).max() > 10.0


@pytest.mark.parametrize("distance", ["world", "surface"])
def test_warp_is_independent_of_model_units(distance):
    """Scaling model and camera by 100 (m -> cm) scales the warped mesh by 100, nothing else."""
    mesh = ball_mesh(24, 12)
    results = []
    for k in (1.0, 100.0):
        camera = look_at_camera(np.multiply(BALL_EYE, k), (0, 0, 0), vertical_fov_deg=30.0, width=640, height=480)
        silhouette = sphere_silhouette(np.multiply(BALL_EYE, k), radius=k)
        pairs = [marker_pair(silhouette, camera, squash(camera), samples=128, **BALL_ST)]
        results.append(warp_mesh_points(mesh.points * k, camera, pairs, distance=distance,
                                        triangles=mesh.triangles) / k)
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=1e-6 * mesh.diagonal)


def test_3d_distance_keeps_markers_close_on_screen_apart():
    """Figure 6: a sheet folded so that marker A (front) and B (back) are 9 px apart on screen
    but far apart on the model. B's drawing moves 20 px; points near A barely follow under
    world or surface distance, and do follow under the traditional 2-D distance."""
    camera = hairpin_camera()
    mesh = grid_surface(hairpin, 20, 222)
    a, b = hairpin_curve("A", 0.2, back=False), hairpin_curve("B", 0.3, back=True)
    pairs = [marker_pair(a, camera, identity, samples=128),
             marker_pair(b, camera, lambda xy: xy + [0.0, 20.0], samples=128)]
    xy, _ = camera.project(mesh.points)
    near_a = (mesh.points[:, 2] == 0.0) & (mesh.points[:, 1] > 0.2) & (mesh.points[:, 1] < 0.3) \
        & (np.abs(mesh.points[:, 0]) < 0.5)
    assert near_a.sum() >= 20
    moved = {}
    for distance in ("world", "surface", "screen"):
        warped = warp_mesh_points(mesh.points, camera, pairs, distance=distance, triangles=mesh.triangles)
        moved[distance] = np.linalg.norm(camera.project(warped)[0] - xy, axis=1)[near_a]
    # measured: world at most 0.45 px, surface 0.016 px, screen 12.3 px (median)
    assert moved["world"].max() < 1.0
    assert moved["surface"].max() < 0.1
    assert np.median(moved["screen"]) > 5.0


def test_surface_distance_falls_back_to_world_on_unreached_pieces():
    """A second sheet that no marker touches has no surface path to the markers: it is warped
    with world distance instead of ending up NaN."""
    camera = hairpin_camera()
    sheet = grid_surface(hairpin, 10, 60)
    second = sheet.points + [3.0, 0.0, 0.0]
    points = np.vstack([sheet.points, second])
    triangles = np.vstack([sheet.triangles, sheet.triangles + len(sheet.points)])
    pairs = [marker_pair(hairpin_curve("A", 0.2, back=False), camera, lambda xy: xy + [5.0, 0.0], samples=64)]
    surface = warp_mesh_points(points, camera, pairs, distance="surface", triangles=triangles,
                               reference_length=6.0)
    world = warp_mesh_points(points, camera, pairs, reference_length=6.0)
    assert np.all(np.isfinite(surface))
    np.testing.assert_allclose(surface[len(sheet.points):], world[len(sheet.points):], atol=1e-9)


def _flipped_front_triangles(camera, mesh, warped, eye, *, min_angle_deg):
    """Triangles facing the camera by more than ``min_angle_deg`` whose screen orientation the
    warp reverses: (how many face it, how many of those flip)."""
    tri, p = mesh.triangles, mesh.points
    normal = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    view = np.asarray(eye) - p[tri].mean(axis=1)
    norms = np.linalg.norm(normal, axis=1) * np.linalg.norm(view, axis=1)
    facing = np.einsum("ij,ij->i", normal, view) > np.sin(np.radians(min_angle_deg)) * norms

    def signed_area(xy):
        e1, e2 = xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 0]]
        return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]

    before, after = signed_area(camera.project(p)[0]), signed_area(camera.project(warped)[0])
    return int(facing.sum()), int(np.sum(facing & (np.sign(before) != np.sign(after))))


@pytest.mark.parametrize("adjust", [False, True])
def test_no_front_facing_triangle_flips(ball, bent_carpet, adjust):
    """The warp keeps every triangle that faces the camera by more than 1° the right way round.

    Triangles within 1° of edge-on, straddling the silhouette at sub-pixel size, may fold:
    the warp is a function of the 3-D point, and near a silhouette points that are close on
    screen lie at different places on the model (measured: 1 to 14 such triangles here).
    """
    for (camera, mesh, _, _, pairs), eye in [(ball, BALL_EYE), (bent_carpet, CARPET_EYE)]:
        warped = warp_mesh_points(mesh.points, camera, pairs, ordinate_adjustment=adjust)
        front, flips = _flipped_front_triangles(camera, mesh, warped, eye, min_angle_deg=1.0)
        assert front > 500 and flips == 0


@pytest.mark.parametrize("distance", ["world", "surface", "screen"])
def test_fast_path_matches_reference(ball, distance):
    camera, mesh, _, _, pairs = ball
    xy, _ = camera.project(mesh.points)
    surface = marker_surface_distances(mesh.points, mesh.triangles, pairs) if distance == "surface" else None
    q = {m: warp_screen_points(xy, mesh.points, pairs, distance=distance, surface_distances=surface, method=m)
         for m in ("fast", "reference")}
    extent = np.linalg.norm(np.ptp(q["reference"], axis=0))
    assert np.abs(q["fast"] - q["reference"]).max() < 1e-6 * extent


def test_fast_path_matches_reference_on_six_pairs(bent_carpet):
    camera, mesh, _, _, pairs = bent_carpet
    xy, _ = camera.project(mesh.points)
    q = {m: warp_screen_points(xy, mesh.points, pairs, method=m) for m in ("fast", "reference")}
    extent = np.linalg.norm(np.ptp(q["reference"], axis=0))
    assert np.abs(q["fast"] - q["reference"]).max() < 1e-6 * extent


# --- what ε, f and w_i of eqs. (3)–(4) do (§5.2, §6.1) ------------------------------------------
#
# Two pairs on a flat carpet seen from straight in front of its middle: border u=0 drawn where
# it is (A), border u=1 drawn moved by SHIFT (B). Each q_A(t) is then p and each q_B(t) is
# p + SHIFT (eq. 1), so eq. (4) moves every point by exactly share * SHIFT, with share =
# w_B ∫c_B / (w_A ∫c_A + w_B ∫c_B): what ε, f and w_i set. The view is mirror-symmetric
# about u = 0.5, so there both markers are equally far and the share is w_B / (w_A + w_B).

SHIFT = np.array([6.0, -4.0])
ROWS = np.linspace(0.1, 0.9, 9)  # v of the points looked at, away from the corners


def _two_borders(weight_a=1.0, weight_b=1.0):
    camera = floor_camera()
    curves = {c.name: c for c in floor_curves()}
    return camera, [marker_pair(curves["border u=0"], camera, identity, weight=weight_a),
                    marker_pair(curves["border u=1"], camera, lambda xy: xy + SHIFT, weight=weight_b)]


def _share(u: float, weights=(1.0, 1.0), **options) -> np.ndarray:
    """B's share of the warp at the points (u, ROWS) of the carpet; asserts they move along SHIFT."""
    camera, pairs = _two_borders(*weights)
    P = floor_carpet(np.full_like(ROWS, u), ROWS)
    xy, _ = camera.project(P)
    moved = warp_screen_points(xy, P, pairs, **options) - xy
    across = np.abs(moved @ [-SHIFT[1], SHIFT[0]]) / np.linalg.norm(SHIFT)
    assert across.max() < 1e-5  # measured at most 7.6e-7 px
    return moved @ SHIFT / (SHIFT @ SHIFT)


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_a_pair_s_weight_sets_its_share_of_the_warp(method):
    """Eq. (4): where both markers are equally far, B's share is w_B / (w_A + w_B)."""
    for weights in [(1.0, 1.0), (1.0, 3.0), (3.0, 1.0), (5.0, 15.0)]:
        share = _share(0.5, weights, method=method)
        # measured: within 2.4e-8 (fast, float32 weights) and 4e-14 (reference, float64) of the ratio
        np.testing.assert_allclose(share, weights[1] / sum(weights), rtol=0, atol=1e-6 if method == "fast" else 1e-12)


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_weights_share_the_warp_between_pairs_on_one_model_marker(ball, method):
    """Two pairs on the same silhouette, one drawn in place and one moved: every vertex moves
    by w_B / (w_A + w_B) of the move, whatever its distances (they are the same for both)."""
    camera, mesh, silhouette, _, _ = ball
    xy, _ = camera.project(mesh.points)
    for weights in [(1.0, 3.0), (2.0, 1.0)]:
        pairs = [marker_pair(silhouette, camera, identity, samples=128, weight=weights[0], **BALL_ST),
                 marker_pair(silhouette, camera, lambda p: p + SHIFT, samples=128, weight=weights[1], **BALL_ST)]
        moved = warp_screen_points(xy, mesh.points, pairs, method=method) - xy
        # measured: within 6.2e-6 px (fast, float32 weights) and 7e-13 px (reference) of the weighted move
        assert np.abs(moved - weights[1] / sum(weights) * SHIFT).max() < 3e-5


def test_marker_point_weights_share_the_warp():
    """Eq. (4) with two §6.3 marker points on one model point: every point moves by the
    weighted mean of their two moves."""
    camera, mesh = ball_camera(), ball_mesh(24, 12)
    xy, _ = camera.project(mesh.points)
    moves = np.array([[12.0, -7.0], [-4.0, 9.0]])
    points = [MarkerPointSamples(name=f"pin {i}", model_xy=xy[40], model_P=mesh.points[40], drawing_xy=xy[40] + move,
                                 weight=w) for i, (move, w) in enumerate(zip(moves, (1.0, 3.0)))]
    for method in ("fast", "reference"):
        moved = warp_screen_points(xy, mesh.points, points, method=method) - xy
        assert np.abs(moved - (moves[0] + 3.0 * moves[1]) / 4.0).max() < 1e-5  # measured 7e-7 px (fast)


def test_small_epsilon_interpolates_and_large_epsilon_smooths():
    """§6.1: "If ε is large, the warp is smoother. If ε is small, the warp is more precise."
    At ε = 1e-4 each border follows its own drawing; as ε grows every share moves towards
    the uniform 1/2 (the spread across the sheet shrinks), and at ε = 1e6 the weights c_i(t)
    are all but equal and every point moves by half the shift."""
    epsilons = [1e-4, 1e-2, 1.0, 1e6]
    shares = {u: np.array([_share(u, epsilon=e) for e in epsilons]) for u in (0.0, 0.25, 0.5, 0.75, 1.0)}
    # measured at ε = 1e-4: on B 0.99942 .. 0.99962, on A 0.00038 .. 0.00058
    assert shares[1.0][0].min() > 0.998 and shares[0.0][0].max() < 0.002
    for u in (0.0, 0.25):
        assert np.all(np.diff(shares[u], axis=0) > 0), u  # measured at u = 0: 0.0005, 0.009, 0.19, 0.5
    for u in (0.75, 1.0):
        assert np.all(np.diff(shares[u], axis=0) < 0), u
    spread = [np.ptp([shares[u][k] for u in shares]) for k in range(len(epsilons))]
    assert np.all(np.diff(spread) < 0), spread
    assert max(np.abs(shares[u][-1] - 0.5).max() for u in shares) < 1e-5  # measured 1.1e-6
    np.testing.assert_allclose(shares[0.5], 0.5, atol=1e-6)  # equally far: 1/2 whatever ε


def test_large_f_leaves_distant_markers_almost_no_influence():
    """§6.1: "If f is large, distant points will have almost no influence." A point a
    quarter of the way across is pulled by the far border less and less as f grows; midway
    both pull equally whatever f."""
    falloffs = [0.25, 1.0, 2.0, 3.0, 5.0]
    quarter = np.array([_share(0.25, f=f) for f in falloffs])
    assert np.all(np.diff(quarter, axis=0) < 0)
    # measured: the far border's share is at most 0.456, 0.320, 0.166, 0.072, 0.0098
    assert quarter[0].min() > 0.4 and quarter[-1].max() < 0.02
    for f in falloffs:
        np.testing.assert_allclose(_share(0.5, f=f), 0.5, atol=1e-6)


# --- §6.3 marker points -----------------------------------------------------------------------

def test_marker_points_alone_translate_and_pull_their_point():
    camera, mesh = ball_camera(), ball_mesh(24, 12)
    xy, _ = camera.project(mesh.points)
    shift = np.array([12.0, -7.0])
    points = [MarkerPointSamples(name=f"pin {i}", model_xy=xy[i], model_P=mesh.points[i], drawing_xy=xy[i] + shift)
              for i in (30, 200)]
    for method in ("fast", "reference"):
        q = warp_screen_points(xy, mesh.points, points, method=method)
        assert np.abs(q - (xy + shift)).max() < 1e-6 * np.linalg.norm(xy, axis=1).max()
    # with a curve pair: the pinned vertex lands (almost) where its marker point says
    pair = marker_pair(sphere_silhouette(BALL_EYE), camera, squash(camera), samples=128, **BALL_ST)
    pin = MarkerPointSamples(name="pin", model_xy=xy[150], model_P=mesh.points[150], drawing_xy=xy[150] + shift)
    q_pinned = warp_screen_points(xy, mesh.points, [pair, pin])
    q_free = warp_screen_points(xy, mesh.points, [pair])
    assert np.linalg.norm(q_pinned[150] - (xy[150] + shift)) < 0.05 * np.linalg.norm(q_free[150] - (xy[150] + shift))


# --- §6.4 ordinate direction adjustment -------------------------------------------------------

def _angle(a, b):
    cos = np.abs(np.einsum("ij,ij->i", a, b)) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, 0, 1)))


@pytest.fixture(scope="module")
def floor_sag():
    """Figure 9's flat carpet on the floor with its front edge drawn sagging: (camera, pairs)."""
    camera = floor_camera()
    curves = floor_curves()
    front = camera.project(curves[0].P)[0]
    width = np.ptp(front[:, 0])

    def sag(xy):
        out = xy.copy()
        along = (xy[:, 0] - front[:, 0].min()) / width
        on_front = np.abs(xy[:, 1] - np.interp(xy[:, 0], front[:, 0], front[:, 1])) < 1e-6
        out[:, 1] += np.where(on_front, 0.07 * width * np.sin(np.pi * np.clip(along, 0, 1)), 0.0)
        return out

    return camera, [marker_pair(c, camera, sag, samples=256) for c in curves]


def test_ordinate_adjustment_bends_isoparameter_lines_like_the_drawing(floor_sag):
    """Figure 9: the drawn front edge sags, so that it meets the (unchanged) right side at 85°
    where the model's projection has 73°. Isoparameter lines v = 0.04 .. 0.2 near it should
    meet the side at about the drawn angle too, as the front edge does (§6.4)."""
    camera, pairs = floor_sag
    d_front = pairs[0].drawing_tangent
    d_side = pairs[1].drawing_tangent
    drawn = _angle(d_front[-1:], d_side[:1])[0]          # corner v = 0, u = 1
    modelled = _angle(pairs[0].model_tangent[-1:], pairs[1].model_tangent[:1])[0]
    assert abs(drawn - modelled) > 10.0
    v = np.linspace(0.04, 0.2, 9)
    du = 0.01
    corner_errors = {}
    for adjust in (False, True):
        st = np.concatenate([np.stack([np.ones_like(v), v], 1), np.stack([np.full_like(v, 1 - du), v], 1)])
        P = floor_carpet(st[:, 0], st[:, 1])
        q = warp_screen_points(camera.project(P)[0], P, pairs, ordinate_adjustment=adjust,
                               reference_length=float(np.linalg.norm([2.0, 1.5])))
        iso = q[: len(v)] - q[len(v):]
        side = np.tile(d_side[:1], (len(v), 1))
        corner_errors[adjust] = np.abs(_angle(iso, side) - drawn)
    # measured: off the drawn angle by 9.1° .. 11.8° without, 0.9° .. 3.7° with adjustment
    assert np.all(corner_errors[True] < 0.5 * corner_errors[False])
    assert corner_errors[True].mean() < 3.0


def _straight_pair(name, direction, st_direction, turn_deg: float, n: int = 64) -> MarkerPairSamples:
    """A straight marker 100 px along ``direction`` on screen and along ``st_direction`` in
    parameter space, drawn in place but with its abscissae turned by ``turn_deg``."""
    t = np.linspace(0.0, 1.0, n)
    direction, st_direction = np.asarray(direction, float), np.asarray(st_direction, float)
    xy = np.array([200.0, 150.0]) + 100.0 * t[:, None] * direction
    a = np.radians(turn_deg)
    turned = direction @ np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]).T
    return MarkerPairSamples(name, model_xy=xy, model_tangent=np.tile(direction, (n, 1)),
                             model_P=np.column_stack([xy / 100.0, np.zeros(n)]),
                             model_st=np.array([0.2, 0.3]) + 0.5 * t[:, None] * st_direction,
                             model_st_tangent=np.tile(st_direction, (n, 1)), drawing_xy=xy,
                             drawing_tangent=np.tile(turned, (n, 1)))


def test_ordinate_adjustment_takes_the_turn_of_the_markers_across_in_parameter_space():
    """Eq. (5) where the answer is known: marker A is drawn unturned, marker B, perpendicular
    to it in parameter space (both oblique to u and v), is drawn turned by 20°. A's ordinates
    take B's turn (A's own systems, parallel to it in parameter space, have no say, whatever
    the distances; nor has a marker point beside it, which has no direction in parameter
    space), and B's take A's (none). With only parallel (or all but parallel) markers, or with
    proposals that cancel (two coincident markers turned by +90° and -90°), the orthogonal
    ordinates are kept, as the paper says."""
    turn = np.radians(20.0)
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    a = _straight_pair("A", (1, 0), (0.6, 0.8), 0.0)
    no_direction = a.model_st_tangent.copy()
    no_direction[5] = 0.0  # a sample without a direction in parameter space takes no part
    a = replace(a, model_st_tangent=no_direction)
    b = _straight_pair("B", (0, 1), (-0.8, 0.6), 20.0)
    pin = MarkerPointSamples(name="pin", model_xy=(250.0, 160.0), model_P=(2.5, 1.6, 0.0), drawing_xy=(250.0, 160.0))
    systems = coordinate_systems([pin, a, b])
    adjusted = adjust_ordinates(systems, cdist(systems.model_P, systems.model_P) / 2.0)
    n = len(a.model_xy)
    np.testing.assert_array_equal(adjusted.drawing_y[[0, 6]], systems.drawing_y[[0, 6]])  # the pin, A's sample 5
    took_turn = np.r_[1:6, 7:n + 1]
    np.testing.assert_allclose(adjusted.drawing_y[took_turn], systems.model_y[took_turn] @ rotation.T, atol=1e-12)
    np.testing.assert_allclose(adjusted.drawing_y[n + 1:], systems.model_y[n + 1:], atol=1e-12)
    assert np.abs(systems.drawing_y[n + 1:] - systems.model_y[n + 1:]).max() > 0.3  # B was drawn turned
    nearly = np.radians(0.005)  # 1 - |ŷ_p · ŷ_p| = 4e-9: the weights c' are all but 0, so is their sum
    for markers in ([a, _straight_pair("C", (0.8, 0.6), (0.6, 0.8), 20.0)],
                    [a, _straight_pair("D", (0, 1), (np.cos(0.9273 + nearly), np.sin(0.9273 + nearly)), 20.0)],
                    [a, _straight_pair("B+", (0, 1), (-0.8, 0.6), 90.0), _straight_pair("B-", (0, 1), (-0.8, 0.6), -90.0)]):
        systems = coordinate_systems(markers)
        kept = adjust_ordinates(systems, cdist(systems.model_P, systems.model_P) / 2.0)
        np.testing.assert_array_equal(kept.drawing_y[:n], systems.drawing_y[:n])


def test_ordinate_adjustment_takes_the_mean_turn_as_a_unit_ordinate():
    """Two coincident markers across A, drawn turned by 20° and 40°, weigh the same for each
    of A's systems: A's ordinates turn by their mean, 30°, and stay unit vectors."""
    a = _straight_pair("A", (1, 0), (0.6, 0.8), 0.0)
    markers = [a, _straight_pair("B", (0, 1), (-0.8, 0.6), 20.0), _straight_pair("C", (0, 1), (-0.8, 0.6), 40.0)]
    systems = coordinate_systems(markers)
    adjusted = adjust_ordinates(systems, cdist(systems.model_P, systems.model_P) / 2.0)
    n, turn = len(a.model_xy), np.radians(30.0)
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    np.testing.assert_allclose(adjusted.drawing_y[:n], systems.model_y[:n] @ rotation.T, atol=1e-12)


def test_ordinate_adjustment_with_surface_distances_on_a_flat_sheet_is_the_world_one(floor_sag):
    """On a flat sheet the distance along the surface is the straight one, so §6.4 with d'
    measured along the surface must give the world-distance warp (to the surface distances'
    own error), adjustment and all."""
    camera, pairs = floor_sag
    mesh = grid_surface(floor_carpet, 20, 15)
    warped = {(d, adjust): camera.project(warp_mesh_points(mesh.points, camera, pairs, distance=d, triangles=mesh.triangles,
                                                           ordinate_adjustment=adjust))[0]
              for d in ("world", "surface") for adjust in (True, False)}
    assert np.abs(warped["world", True] - warped["world", False]).max() > 3.0  # measured 5.7 px: §6.4 acts
    assert np.abs(warped["surface", True] - warped["world", True]).max() < 0.3  # measured 0.056 px (0.11 without §6.4)


def test_the_defaults_are_the_paper_s_and_the_node_s():
    """§6.1: ε = 1e-4 and f between 2 and 3, the same defaults for ε' and f' (§6.4); every
    entry point defaults to what the warp node declares (the exact stage's radius ρ too)."""
    import inspect

    from celtex.nodes.warp import WarpNode

    declared = {p.name: p.default for p in WarpNode.params}
    checked = set()
    for function in (warp_screen_points, adjust_ordinates):
        for name, parameter in inspect.signature(function).parameters.items():
            if name in ("epsilon", "f", "epsilon_adj", "f_adj", "exact_radius"):
                assert parameter.default == declared[name], (function.__name__, name)
                checked.add(name)
    assert checked == {"epsilon", "f", "epsilon_adj", "f_adj", "exact_radius"}
    assert declared["epsilon"] == declared["epsilon_adj"] == 1e-4 and 2 <= declared["f"] == declared["f_adj"] <= 3


def test_the_quadrature_integrates_over_t_from_0_to_1():
    """Each pair's trapezoid weights sum to ∫_0^1 dt = 1, open (half weight at the ends) or
    closed (uniform), so that w_i alone sets a pair's share in eq. (4) whatever its kind."""
    curve = carpet_curves()[2]
    xy, _ = carpet_camera().project(curve.P)
    open_pair = pair_samples_from_polylines("edge", xy, curve.P, curve.st, xy, samples=33)
    closed = marker_pair(sphere_silhouette(BALL_EYE), ball_camera(), identity, samples=32, **BALL_ST)
    t_open, t_closed = np.linspace(0.0, 1.0, 33), np.arange(32) / 32
    assert open_pair.quadrature.sum() == pytest.approx(1.0, abs=1e-12)
    assert open_pair.quadrature @ t_open == pytest.approx(0.5, abs=1e-12)  # exact for linear functions
    assert closed.quadrature.sum() == pytest.approx(1.0, abs=1e-12)
    assert closed.quadrature @ np.cos(2 * np.pi * t_closed) == pytest.approx(0.0, abs=1e-12)  # periodic: exact
    np.testing.assert_allclose(closed.quadrature, 1 / 32)


# --- pairing ----------------------------------------------------------------------------------

def test_align_pair_recovers_orientation_and_phase(ball):
    camera, _, silhouette, drawing, (reference,) = ball
    xy, _ = camera.project(silhouette.P)
    spacing = polyline_length(drawing(xy), True) / len(reference.drawing_xy)
    for scrambled in (np.roll(drawing(xy)[::-1], 700, axis=0), np.roll(drawing(xy), -333, axis=0)):
        pair = pair_samples_from_polylines("silhouette", xy, silhouette.P, silhouette.st, scrambled,
                                           closed=True, **BALL_ST)
        assert np.linalg.norm(pair.drawing_xy - reference.drawing_xy, axis=1).max() < spacing
        assert np.all(np.einsum("ij,ij->i", pair.drawing_tangent, reference.drawing_tangent) > 0)
    curve = carpet_curves()[2]
    camera = carpet_camera()
    xy, _ = camera.project(curve.P)
    forward = pair_samples_from_polylines("edge", xy, curve.P, curve.st, bend(xy, camera), align=False)
    backward = pair_samples_from_polylines("edge", xy, curve.P, curve.st, bend(xy, camera)[::-1])
    np.testing.assert_allclose(backward.model_xy, forward.model_xy, atol=1e-9)  # the whole marker: the ends reach
    np.testing.assert_allclose(backward.drawing_xy, forward.drawing_xy, atol=1e-9)
    np.testing.assert_allclose(backward.drawing_tangent, forward.drawing_tangent, atol=1e-9)


def _curl(t):
    """A border curling 300° round a circle of radius 150 px (t its arclength fraction)."""
    angle = np.radians(300.0) * np.asarray(t)
    return np.column_stack([300 + 150 * np.cos(angle), 300 + 150 * np.sin(angle)])


def _curl_marker(n: int = 600):
    t = np.linspace(0.0, 1.0, n)
    xy = _curl(t)
    return xy, np.column_stack([xy / 100.0, np.zeros(n)]), np.column_stack([t, np.zeros(n)])


def test_a_short_stroke_over_part_of_a_curled_border_is_not_turned_round():
    """A border curling 300° (partly hidden in the drawing) and a stroke 3 px outside its first
    30 %: a best fit of the normalised shapes (celtex's orientation before warp v3) reverses the
    stroke and stretches the whole marker onto it. The stroke's ends put it along the marker,
    over 0-0.3, and the exact warp then lands the model's point at 15 % on the stroke's middle."""
    xy, P, st = _curl_marker()
    stroke = 300 + (_curl(np.linspace(0.0, 0.3, 200)) - 300) * (153.0 / 150.0)
    pair = pair_samples_from_polylines("side", xy, P, st, stroke, samples=64)
    assert np.linalg.norm(pair.drawing_xy[0] - stroke[0]) < 1e-9            # run along, not turned round
    assert np.linalg.norm(pair.model_xy[-1] - _curl([0.3])[0]) < 0.5         # measured 0.005 px: the stretch it covers
    assert np.linalg.norm(pair.drawing_xy - pair.model_xy, axis=1).max() < 3.1  # measured 3.0 px: the stroke's offset
    middle = _curl([0.15])
    q = warp_screen_points(middle, np.column_stack([middle / 100.0, [0.0]]), [pair],
                           reference_length=float(np.linalg.norm(np.ptp(P, axis=0))), exact=True)
    assert np.linalg.norm(q[0] - (300 + (middle[0] - 300) * (153.0 / 150.0))) < 0.5  # measured 0.003 px


def test_an_open_pair_s_orientation_its_override_and_a_near_tie():
    xy, P, st = _curl_marker()
    stroke = _curl(np.linspace(0.6, 0.3, 100)) + 2.0                         # drawn the other way, over 0.3-0.6
    found = open_orientation(xy, stroke)
    assert found.reverse and found.by == "ends" and found.model_range == pytest.approx((0.3, 0.6), abs=0.01)
    assert found.margin == pytest.approx(1.0, abs=0.05)                      # measured 1.00
    assert open_orientation(xy, stroke, reverse=False).reverse is False      # celtex:reverse overrides
    assert open_orientation(xy, stroke, model_range=(0.1, 0.7)).model_range == (0.1, 0.7)
    reached = open_orientation(xy, _curl(np.linspace(0.05, 0.9, 100)))       # ends a little short: the whole
    assert reached.model_range == (0.0, 1.0) and not reached.reverse
    centre = _curl([0.5])[0]
    normal = (centre - 300) / 150.0
    across = centre + np.linspace(-20, 20, 50)[:, None] * normal             # a stroke across the marker
    tie = open_orientation(xy, across)
    assert tie.near_tie and tie.model_range == (0.0, 1.0) and tie.by == "nearer ends"


class _Messages:
    def __init__(self):
        self.notes, self.warnings = [], []

    def note(self, text, where=None, subject=None):
        self.notes.append(text)

    def warn(self, text, where=None, subject=None):
        self.warnings.append((text, where, subject))


def test_pairing_reports_each_open_pair_s_choice_and_warns_of_a_near_tie():
    from celtex.nodes.markers_layer import PairSpec
    from celtex.nodes.warp_pairs import ModelPolyline, pair_samples

    xy, P, st = _curl_marker()
    model = ModelPolyline(xy, P, st, closed=False)

    class Stroke:  # a drawing marker: evaluate(t) on its polyline
        closed = False

        def __init__(self, points):
            self.points = points

        def evaluate(self, t):
            arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(self.points, axis=0), axis=1))])
            return np.column_stack([np.interp(np.asarray(t) * arc[-1], arc, self.points[:, c]) for c in range(2)])

    messages = _Messages()
    spec = PairSpec("side", "border:u0", "side", 1.0)
    pair, found = pair_samples(spec, model, Stroke(_curl(np.linspace(0.3, 0.0, 50))), samples=64,
                               periodic=(False, False), frame=4, report=messages)
    assert found.reverse and found.model_range[0] == 0.0 and not messages.warnings
    assert np.linalg.norm(pair.drawing_xy[0] - xy[0]) < 1e-6                 # the stroke taken backwards
    centre = _curl([0.5])[0]
    across = Stroke(centre + np.linspace(-20, 20, 50)[:, None] * (centre - 300) / 150.0)
    pair_samples(spec, model, across, samples=64, periodic=(False, False), frame=4, report=messages)
    ((text, where, subject),) = messages.warnings
    assert text.startswith("marker pair 'side' on frame 4: the ends of stroke 'side' lie") and "near tie" in text
    assert subject == "side" and where == pytest.approx(tuple(across.points[0]))
    messages.warnings.clear()
    pair_samples(replace(spec, reverse=True), model, across, samples=64, periodic=(False, False), frame=4,
                 report=messages)
    assert not messages.warnings                                             # the user has said which way


class _Stroke:
    """A drawing marker as pairing sees one: ``evaluate(t)`` along its polyline (t its arclength fraction)."""

    def __init__(self, points, closed: bool = False):
        self.points, self.closed = np.asarray(points, float), closed

    def evaluate(self, t):
        points = np.vstack([self.points, self.points[:1]]) if self.closed else self.points
        arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
        return np.column_stack([np.interp(np.asarray(t) * arc[-1], arc, points[:, c]) for c in range(2)])


def test_a_pair_s_model_range_gives_the_stretch_its_stroke_covers():
    from celtex.nodes.markers_layer import PairSpec
    from celtex.nodes.warp_pairs import ModelPolyline, pair_samples

    xy, P, st = _curl_marker()
    stroke = _Stroke(_curl(np.linspace(0.5, 0.8, 100)) * 1.0 + 40.0)      # drawn 57 px aside
    spec = PairSpec("side", "border:u0", "side", 1.0, model_range=(0.5, 0.8))
    pair, found = pair_samples(spec, ModelPolyline(xy, P, st, closed=False), stroke, samples=64,
                               periodic=(False, False))
    assert found.model_range == (0.5, 0.8) and not found.reverse
    np.testing.assert_allclose(pair.model_xy[[0, -1]], _curl([0.5, 0.8]), atol=0.05)  # measured 0.0 px
    np.testing.assert_allclose(pair.model_st[[0, -1], 0], [0.5, 0.8], atol=1e-3)


def test_an_open_stroke_over_part_of_a_closed_model_marker_pairs_that_stretch():
    """A silhouette the drawing shows only part of (issue 12): an open stroke over a quarter
    of a closed outline, across the loop's first point, drawn either way round."""
    from celtex.nodes.markers_layer import PairSpec
    from celtex.nodes.warp_pairs import ModelPolyline, pair_samples

    n = 720
    angle = 2 * np.pi * np.arange(n) / n
    loop = np.column_stack([300 + 150 * np.cos(angle), 300 + 150 * np.sin(angle)])
    model = ModelPolyline(loop, np.column_stack([loop / 100.0, np.zeros(n)]),
                          np.column_stack([np.arange(n) / n, np.full(n, 0.5)]), closed=True)
    arc = np.radians(np.linspace(-45.0, 45.0, 90))
    stroke = np.column_stack([300 + 152 * np.cos(arc), 300 + 152 * np.sin(arc)])
    spec = PairSpec("rim", "silhouette:0", "rim", 1.0)
    for drawn, backwards in ((stroke, False), (stroke[::-1], True)):
        pair, found = pair_samples(spec, model, _Stroke(drawn), samples=64, periodic=(True, False))
        assert found.reverse is backwards and found.by == "ends"
        assert found.model_range == pytest.approx((0.875, 0.125), abs=1e-3)  # passing the loop's first point
        assert not pair.closed
        np.testing.assert_allclose(pair.model_xy[[0, -1]], loop[[n * 7 // 8, n // 8]], atol=0.1)
        assert np.linalg.norm(pair.drawing_xy - pair.model_xy, axis=1).max() < 2.1  # measured 2.0 px: the offset
        assert np.all((pair.model_st[:, 0] > 0.87) | (pair.model_st[:, 0] < 0.13))  # st across the seam
    reversed_spec = replace(spec, reverse=True)                      # the other way round the loop, as told
    pair, found = pair_samples(reversed_spec, model, _Stroke(stroke), samples=64, periodic=(True, False))
    assert found.reverse and found.model_range == pytest.approx((0.125, 0.875), abs=1e-3)


def test_st_is_sampled_across_the_u_seam():
    """Seen from above, the ball's silhouette winds once round in u: its st samples and st
    tangents must stay right across the seam (u wraps from 1 to 0)."""
    eye = (0.0, 6.0, 0.5)
    camera = look_at_camera(eye, (0, 0, 0), up=(0, 0, -1), vertical_fov_deg=30.0, width=640, height=480)
    silhouette = sphere_silhouette(eye)
    pair = marker_pair(silhouette, camera, identity, samples=200, **BALL_ST)
    du = (pair.model_st - sphere_st(pair.model_P) + 0.5) % 1.0 - 0.5
    assert np.abs(du).max() < 1e-4
    direction = pair.model_st_tangent / np.linalg.norm(pair.model_st_tangent, axis=1, keepdims=True)
    turn = np.einsum("ij,ij->i", direction, np.roll(direction, -1, axis=0))
    assert turn.min() > np.cos(np.radians(5.0))   # the st direction turns smoothly, seam included
    assert np.ptp(pair.model_st[:, 0]) > 0.9       # it does go round


# --- surface distance -------------------------------------------------------------------------

def test_surface_distance_matches_great_circles():
    mesh = grid_surface(sphere, 96, 48)
    rng = np.random.default_rng(7)
    sources = rng.normal(size=(12, 3))
    sources /= np.linalg.norm(sources, axis=1, keepdims=True)
    result = surface_distances(mesh.points, mesh.triangles, sources)
    targets = mesh.points / np.linalg.norm(mesh.points, axis=1, keepdims=True)
    exact = np.arccos(np.clip(sources @ targets.T, -1, 1))
    far = exact > 0.3
    relative = (result.to_vertices[far] - exact[far]) / exact[far]
    # measured: mean 0.35 %, 99th percentile 1.7 %, worst 2.4 %; mesh edges only: 7 %, 33 %
    assert np.abs(relative).mean() < 0.01
    assert np.percentile(np.abs(relative), 99) < 0.03
    exact_between = np.arccos(np.clip(sources @ sources.T, -1, 1))
    np.testing.assert_allclose(result.between_sources, exact_between, rtol=0.03, atol=1e-6)
    edges_only = surface_distances(mesh.points, mesh.triangles, sources, radius=1.0)
    assert np.abs((edges_only.to_vertices[far] - exact[far]) / exact[far]).mean() > 0.05


def test_anchor_samples_interpolate_surface_distances(ball):
    """Dijkstra from anchors one mesh edge apart, interpolated along each curve, against
    dijkstra from every sample: the same distances to well within the graph's own error."""
    camera, mesh, _, _, pairs = ball
    pin = MarkerPointSamples(name="pin", model_xy=(300.0, 200.0), model_P=mesh.points[300], drawing_xy=(300.0, 200.0))
    markers = [*pairs, pin]
    every = marker_surface_distances(mesh.points, mesh.triangles, markers, spacing=0.0)
    anchored = marker_surface_distances(mesh.points, mesh.triangles, markers, spacing=1.0)
    edge = median_edge_length(mesh.points, mesh.triangles)
    far = every.to_vertices > 2.0 * edge
    relative = np.abs(anchored.to_vertices[far] - every.to_vertices[far]) / every.to_vertices[far]
    # measured: mean 0.1 %, worst 2.8 % (the graph's own error is 0.4 % mean, 2.5 % worst)
    assert relative.mean() < 3e-3 and relative.max() < 0.05
    # near a sample, interpolating across one anchor spacing errs by at most half of it
    assert np.abs(anchored.between_sources - every.between_sources).max() < 0.6 * edge
    np.testing.assert_allclose(anchored.to_vertices[-1], every.to_vertices[-1], rtol=1e-6)  # the pin: an anchor


# --- bad input --------------------------------------------------------------------------------

def _polylines():
    curve = carpet_curves()[2]
    xy, _ = carpet_camera().project(curve.P)
    return curve, xy


def test_bad_markers_raise_clear_errors():
    curve, xy = _polylines()
    with pytest.raises(ValueError, match=r"'edge'.*drawing.*1 point.*at least two"):
        pair_samples_from_polylines("edge", xy, curve.P, curve.st, xy[:1])
    bad = xy.copy()
    bad[5, 1] = np.nan
    with pytest.raises(ValueError, match=r"'edge'.*drawing.*NaN"):
        pair_samples_from_polylines("edge", xy, curve.P, curve.st, bad)
    with pytest.raises(ValueError, match=r"'edge'.*drawing.*zero length"):
        pair_samples_from_polylines("edge", xy, curve.P, curve.st, np.tile(xy[:1], (10, 1)))
    for weight in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match=r"'edge'.*weight"):
            pair_samples_from_polylines("edge", xy, curve.P, curve.st, xy, weight=weight)
    good = pair_samples_from_polylines("edge", xy, curve.P, curve.st, xy, samples=16)
    with pytest.raises(ValueError, match=r"'edge'.*at least two"):
        MarkerPairSamples(**{**good.__dict__, "drawing_xy": good.drawing_xy[:1]})
    with pytest.raises(ValueError, match=r"'edge'.*model_P.*shape"):
        MarkerPairSamples(**{**good.__dict__, "model_P": good.model_P[:, :2]})
    with pytest.raises(ValueError, match=r"'pin'.*weight"):
        MarkerPointSamples(name="pin", model_xy=(1, 2), model_P=(0, 0, 0), drawing_xy=(1, 2), weight=0)


def test_bad_warp_inputs_raise_clear_errors():
    curve, xy = _polylines()
    pair = pair_samples_from_polylines("edge", xy, curve.P, curve.st, xy, samples=16)
    with pytest.raises(ValueError, match="surface_distances"):
        warp_screen_points(xy, curve.P, [pair], distance="surface")
    with pytest.raises(ValueError, match="at least one marker"):
        warp_screen_points(xy, curve.P, [])
    bad = curve.P.copy()
    bad[3, 0] = np.inf
    with pytest.raises(ValueError, match="p_world.*NaN or infinite"):
        warp_screen_points(xy, bad, [pair])
    with pytest.raises(ValueError, match="distance"):
        warp_screen_points(xy, curve.P, [pair], distance="manhattan")
    surface = marker_surface_distances(curve.P, np.array([[0, 1, 2]]), [pair])
    to, between = surface.to_vertices, surface.between_sources
    for wrong in (SurfaceDistances(to[:-1], between), SurfaceDistances(to[:, :-1], between),
                  SurfaceDistances(np.pad(to, ((0, 1), (0, 0))), between), SurfaceDistances(np.pad(to, ((0, 0), (0, 1))), between),
                  SurfaceDistances(to, between[:-1]), SurfaceDistances(to, np.pad(between, ((0, 0), (0, 1))))):
        with pytest.raises(ValueError, match=r"surface_distances must be \(16, \d+\) and \(16, 16\)"):
            warp_screen_points(xy, curve.P, [pair], distance="surface", surface_distances=wrong)
    for bad in ({"epsilon": 0.0}, {"epsilon": -1e-4}, {"f": 0.0}, {"f": -1.0}, {"epsilon_adj": 0.0},
                {"epsilon_adj": -1e-4}, {"f_adj": 0.0}, {"f_adj": -0.5}, {"reference_length": 0.0},
                {"reference_length": -2.0}, {"reference_length": np.inf}):
        with pytest.raises(ValueError, match="must be positive"):
            warp_screen_points(xy, curve.P, [pair], **bad)
    for small in ({"epsilon": 1e-12}, {"f": 0.5}, {"epsilon_adj": 1e-12}, {"f_adj": 0.5}, {"reference_length": 0.5}):
        assert np.all(np.isfinite(warp_screen_points(xy, curve.P, [pair], **small)))  # small is not bad
