"""Curve fitting (§4.2) against analytic ground truth: the perspective silhouette of a sphere
(the projection of the circle where the cone from the eye touches it), a rectangle's projected
edges, and the surfaces themselves evaluated at the markers' (u, v)."""

import numpy as np
import pytest
from analytic_surfaces import BentSheet, Rectangle, Sphere, render_uv_image
from scipy.spatial import cKDTree

from celtex.nodes import bspline
from celtex.nodes.camera import look_at_camera
from celtex.nodes.fit import FitError, fit_chain, fit_fixed, fit_points, fit_trace
from celtex.nodes.silhouette import find_chains

# one camera geometry; the silhouette's radius is 150 px at 512² and 600 px at 2048²
_DIRECTION = np.array([0.0, -6.0, 3.5]) / np.linalg.norm([0.0, -6.0, 3.5])
_FOCAL_UNITS = 1 / np.tan(np.radians(20))  # focal length in half-heights for a 40° fov
SPHERE_EYE = _DIRECTION * np.sqrt((_FOCAL_UNITS / (2 * 150 / 512)) ** 2 + 1)


def _sphere_case(size):
    camera = look_at_camera(SPHERE_EYE, (0, 0, 0), (0, 0, 1), vertical_fov_deg=40, width=size, height=size)
    sphere = Sphere((0, 0, 0), 1.0)
    (chain,) = find_chains(render_uv_image(camera, [sphere]), periodic=sphere.periodic)
    truth, _ = camera.project(sphere.silhouette_points(SPHERE_EYE, n=40000))
    return camera, sphere, chain, truth


@pytest.fixture(scope="module", params=[512, 2048])
def sphere_case(request):
    return _sphere_case(request.param)


def _distances(curve_pts, truth_pts):
    """Both ways between two dense polylines: curve→truth and truth→curve nearest distances."""
    return np.concatenate([cKDTree(truth_pts).query(curve_pts)[0], cKDTree(curve_pts).query(truth_pts)[0]])


def _scores(d: np.ndarray) -> tuple[float, float]:
    return float(np.sqrt(np.mean(d**2))), float(d.max())


def test_the_raw_pixel_corners_fail_the_fit_bounds(sphere_case):
    """The staircase of pixel corners itself, unfitted, against the conic: what a fit must
    beat, and does below (the bounds there are tighter than these scores)."""
    _, _, chain, truth = sphere_case
    rms, worst = _scores(_distances(chain.xy, truth))
    assert rms > 0.35 and worst > 0.65  # measured rms 0.40, max 0.70 at 512² and 2048²


def test_fitted_silhouette_matches_the_analytic_conic(sphere_case):
    """The model marker (image curve with its st and P companions, whose count the pole
    drives) lies on the conic far closer than its pixel corners do."""
    camera, sphere, chain, truth = sphere_case
    radius = 0.5 * np.ptp(truth[:, 0])
    assert radius == pytest.approx(150 * camera.width / 512, rel=0.02)
    marker = fit_chain(chain, periodic=sphere.periodic)
    assert marker.closed and marker.label == "silhouette"
    rms, worst = _scores(_distances(marker.sample(40000), truth))
    print(f"{camera.width}²: radius {radius:.0f} px, {marker.n_control} control points, rms {rms:.3f} px, max {worst:.3f} px")
    assert rms < 0.07  # measured 0.023 (512²), 0.034 (2048²); the raw corners 0.40
    assert worst < 0.15  # measured 0.060, 0.077; the raw corners 0.70


def test_image_curve_fitted_to_its_error_bound_matches_the_analytic_conic(sphere_case):
    """The image curve alone, with as few control points as max_error = 1 px allows: its
    largest deviation from its data is what sets the count, so it must still lie on the
    conic well inside the staircase (a bound on the rms deviation instead lets 5-6 control
    points through, 0.8-1.3 px off the conic)."""
    camera, _, chain, truth = sphere_case
    found = fit_points(chain.xy, closed=True, max_error=1.0)
    t = np.linspace(0.0, 1.0, 40000, endpoint=False)
    rms, worst = _scores(_distances(bspline.evaluate(found.ctrl, t, closed=True), truth))
    print(f"{camera.width}²: image curve alone, {len(found.ctrl)} control points, rms {rms:.3f} px, max {worst:.3f} px")
    assert rms < 0.3  # measured 0.215 (512², 6 control points), 0.195 (2048², 9)
    assert worst < 0.6  # measured 0.330, 0.454; the raw corners 0.70


def test_control_point_count_is_near_the_smallest_that_meets_the_bound(sphere_case):
    _, _, chain, _ = sphere_case
    found = fit_points(chain.xy, closed=True, max_error=1.0)
    assert found.max_error <= 1.0
    k_min = bspline.min_control_points(closed=True)
    errors = {k: fit_fixed(chain.xy, k, closed=True).max_error for k in range(k_min, len(found.ctrl) + 1)}
    smallest = min(k for k, e in errors.items() if e <= 1.0)
    assert len(found.ctrl) <= 1.5 * smallest
    # and a tighter bound needs at least as many
    tight = fit_points(chain.xy, closed=True, max_error=0.8)
    assert len(tight.ctrl) >= len(found.ctrl)


def test_control_points_grow_with_the_silhouette_size():
    small = fit_points(_sphere_case(512)[2].xy, closed=True, max_error=0.8)
    large = fit_points(_sphere_case(1024)[2].xy, closed=True, max_error=0.8)
    assert len(large.ctrl) > len(small.ctrl)


def test_sphere_marker_lies_on_the_surface_at_its_uv(sphere_case):
    camera, sphere, chain, _ = sphere_case
    marker = fit_chain(chain, periodic=sphere.periodic)
    np.testing.assert_array_equal(marker.st_wrap, [1.0, 0.0])  # the limb goes once round the pole
    t = bspline.uniform_parameters(2000, closed=True)
    st = marker.evaluate_st(t)
    projected, _ = camera.project(sphere.point(np.mod(st[:, 0], 1.0), st[:, 1]))
    assert np.max(np.linalg.norm(projected - marker.evaluate(t), axis=1)) < 1.0  # measured 0.58 px
    projected_P, _ = camera.project(marker.evaluate_P(t))
    assert np.max(np.linalg.norm(projected_P - marker.evaluate(t), axis=1)) < 1.0  # measured 0.49 px


@pytest.fixture(scope="module")
def rectangle_case():
    camera = look_at_camera((1.5, -4, 3), (0.3, 0.2, 0), (0, 0, 1), vertical_fov_deg=40, width=512, height=512)
    rect = Rectangle((-1, -0.7, 0), (2.2, 0, 0.3), (0.3, 1.6, 0))
    return camera, rect, find_chains(render_uv_image(camera, [rect]))


def _segment_distance(points, a, b):
    ab = b - a
    lam = np.clip((points - a) @ ab / (ab @ ab), 0, 1)
    return np.linalg.norm(points - (a + lam[:, None] * ab), axis=1)


def test_rectangle_borders_fit_their_projected_edges(rectangle_case):
    camera, rect, chains = rectangle_case
    ends = {"border:u0": ((0, 0), (0, 1)), "border:u1": ((1, 0), (1, 1)),
            "border:v0": ((0, 0), (1, 0)), "border:v1": ((0, 1), (1, 1))}
    for chain in chains:
        marker = fit_chain(chain)
        (u0, v0), (u1, v1) = ends[marker.label]
        corners, _ = camera.project(rect.point(np.array([u0, u1]), np.array([v0, v1])))
        d = _segment_distance(marker.sample(2000), corners[0], corners[1])
        # measured over the four: rms at most 0.114 px (the raw corners 0.30 .. 0.41)
        assert np.sqrt(np.mean(d**2)) < 0.2, marker.label
        # the open fit interpolates its end points, pixel corners as far off as the staircase:
        # measured at most 0.60 px there, 0.372 px away from the last 3 % (the raw corners 0.51 .. 0.70)
        assert d.max() < 0.75, marker.label
        assert d[60:-60].max() < 0.45, marker.label
        # the marker lies on the surface where its st says
        t = np.linspace(0, 1, 500)
        st = marker.evaluate_st(t)
        projected, _ = camera.project(rect.point(st[:, 0], st[:, 1]))
        assert np.max(np.linalg.norm(projected - marker.evaluate(t), axis=1)) < 1.0, marker.label  # measured 0.71


def test_bent_sheet_markers_lie_on_the_surface_at_their_uv():
    eye = np.array([0.4, 2.0, 8.0])
    camera = look_at_camera(eye, (0, 0.6, 0.9), (0, 1, 0), vertical_fov_deg=35, width=256, height=256)
    sheet = BentSheet()
    chains = [c for c in find_chains(render_uv_image(camera, [sheet])) if len(c.xy) > 10]
    assert len(chains) >= 6
    t = np.linspace(0, 1, 400)
    for chain in chains:
        marker = fit_chain(chain, periodic=sheet.periodic)
        st = marker.evaluate_st(t)
        projected, _ = camera.project(sheet.point(st[:, 0], st[:, 1]))
        assert np.max(np.linalg.norm(projected - marker.evaluate(t), axis=1)) < 1.0, marker.label  # measured 0.71


def test_drawing_traces_fit_open_and_closed():
    # a traced stroke: pixel centres along a sine, and a closed ellipse, rounded to pixels
    x = np.arange(20, 300, dtype=float)
    stroke = np.stack([x, np.round(120 + 40 * np.sin(x / 45.0))], axis=1) + 0.5
    marker = fit_trace(stroke, max_error=1.0)
    assert marker.label == "drawing" and marker.st is None and not marker.closed
    np.testing.assert_allclose(marker.evaluate([0.0, 1.0]), stroke[[0, -1]], atol=1e-3)  # ends kept
    exact = np.stack([x + 0.5, 120.5 + 40 * np.sin(x / 45.0)], axis=1)
    assert cKDTree(marker.sample(5000)).query(exact)[0].max() < 0.4  # measured 0.28 px; the rounded stroke 0.50
    a = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ellipse = np.round(np.stack([200 + 90 * np.cos(a), 150 + 50 * np.sin(a)], axis=1))
    loop = fit_trace(ellipse, closed=True, max_error=1.0)
    assert loop.closed
    exact = np.stack([200 + 90 * np.cos(a), 150 + 50 * np.sin(a)], axis=1)
    d = cKDTree(loop.sample(5000)).query(exact)[0]
    assert np.sqrt(np.mean(d**2)) < 0.38  # measured 0.33 px; the rounded points 0.42
    assert d.max() < 0.65  # measured 0.56 px; the rounded points 0.69


def test_two_point_trace_is_the_straight_segment():
    marker = fit_trace([[10.0, 20.0], [50.0, 80.0]])
    t = np.linspace(0, 1, 11)
    np.testing.assert_allclose(marker.evaluate(t), np.array([10.0, 20.0]) + t[:, None] * [40.0, 60.0], atol=1e-3)


def test_bad_curves_are_refused_clearly():
    with pytest.raises(FitError, match="at least 2 distinct points"):
        fit_trace([[3.0, 4.0]])
    with pytest.raises(FitError, match="at least 2 distinct points"):
        fit_trace([[3.0, 4.0], [3.0, 4.0], [3.0, 4.0]])
    with pytest.raises(FitError, match="NaN"):
        fit_trace([[0.0, 0.0], [1.0, np.nan], [2.0, 0.0]])
    with pytest.raises(FitError, match=r"\(N, 2\)"):
        fit_trace(np.zeros((5, 3)))
    for bad in (0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="max_error must be a positive number of pixels"):
            fit_trace([[0.0, 0.0], [5.0, 0.0]], max_error=bad)
    # noise far above the bound cannot be met with few control points
    rng = np.random.default_rng(1)
    noisy = np.stack([np.arange(40.0), rng.normal(scale=20, size=40)], axis=1)
    with pytest.raises(FitError, match="cannot fit"):
        fit_points(noisy, max_error=0.5, max_control_points=8)

