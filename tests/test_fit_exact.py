"""The least squares of the fit (§4.2) on exact data, no pixel staircase: samples of a circle,
where the cubic's own approximation error is all that is left, and a few points with many
control points, where the smoothing penalty alone decides the curve between them.
tests/test_fit.py fits pixel chains against analytic curves."""

import numpy as np
import pytest

from celtex.nodes import bspline
from celtex.nodes.fit import fit_fixed, fit_points


def _circle(angles, centre=(100.0, 80.0), radius=50.0):
    return np.stack([centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)], axis=1)


def _off_circle(ctrl, closed, centre=(100.0, 80.0), radius=50.0):
    t = np.linspace(0.0, 1.0, 4000, endpoint=not closed)
    curve = bspline.evaluate(ctrl, t, closed=closed)
    return np.abs(np.hypot(curve[:, 0] - centre[0], curve[:, 1] - centre[1]) - radius)


def test_exact_samples_of_a_circle_are_fitted_to_a_thousandth_of_a_pixel_and_the_error_reported_is_the_true_one():
    """No staircase here: what is left is the cubic's own approximation error, tiny for a
    circle of radius 50 px with 24 control points (closed) or 16 over half of it (open),
    and the error the fit reports is the distance of its data from the curve at ``t``."""
    loop = _circle(np.linspace(0.0, 2 * np.pi, 400, endpoint=False))
    closed = fit_fixed(loop, 24, closed=True)
    assert _off_circle(closed.ctrl, True).max() < 5e-4  # measured 3.3e-4 px
    half = _circle(np.linspace(0.0, np.pi, 300))
    opened = fit_fixed(half, 16)
    assert _off_circle(opened.ctrl, False).max() < 0.012  # measured 0.0090 px, near the ends
    np.testing.assert_allclose(bspline.evaluate(opened.ctrl, [0.0, 1.0]), half[[0, -1]], atol=1e-9)  # ends held
    for fit, data in ((closed, loop), (opened, half)):
        d = np.linalg.norm(data - bspline.evaluate(fit.ctrl, fit.t, closed=fit.closed), axis=1)
        assert fit.max_error == pytest.approx(d.max(), rel=1e-9) and fit.rms_error == pytest.approx(np.sqrt(np.mean(d**2)), rel=1e-9)
        assert fit.max_error < 0.01  # measured 3.3e-4 and 0.0090 px
    assert opened.t[0] == 0.0 and opened.t[-1] == 1.0 and np.all(np.diff(opened.t) > 0)
    # as few control points as a tight bound allows on exact data
    found = fit_points(half, max_error=0.01)
    assert found.max_error <= 0.01 and 12 <= len(found.ctrl) <= 18  # measured 15, 0.0098 px


def test_where_the_data_leave_control_points_free_the_curve_is_the_smoothest_through_them():
    """Six points of a circle, closed, and five of a quarter circle, open, with four times
    the control points the data pin down: the second-difference penalty (tiny, but alone
    deciding the free control points) makes the curve through them round, not wavy."""
    closed = fit_fixed(_circle(np.linspace(0.0, 2 * np.pi, 6, endpoint=False)), 24, closed=True)
    assert closed.max_error < 1.5e-6  # measured 9.5e-7 px: through the points, but for the penalty's tiny pull
    assert _off_circle(closed.ctrl, True).max() < 0.2  # measured 0.148 px between them
    opened = fit_fixed(_circle(np.linspace(0.0, np.pi / 2, 5)), 16)
    assert opened.max_error < 7e-7  # measured 4.8e-7 px
    assert _off_circle(opened.ctrl, False).max() < 0.2  # measured 0.162 px


def test_the_companion_error_is_in_image_pixels_whatever_the_companion_s_origin_and_units():
    """A companion's error is how far along the image curve its surface point moves when
    refitted with twice the control points: moving the world origin of P, or measuring it
    in other units, changes nothing; a wavy companion needs more control points, and its
    error falls as the count grows."""
    angles = np.linspace(0.0, np.pi, 300)
    half = _circle(angles)
    companion = np.stack([angles / np.pi, np.sin(3 * angles) ** 2, np.cos(angles)], axis=1)
    errors = []
    for count in (6, 10, 16):
        here = fit_fixed(half, count, companions=[companion]).companion_errors[0]
        moved = fit_fixed(half, count, companions=[companion + [1000.0, -500.0, 250.0]]).companion_errors[0]
        scaled = fit_fixed(half, count, companions=[40.0 * companion]).companion_errors[0]
        assert moved == pytest.approx(here, rel=1e-6) and scaled == pytest.approx(here, rel=1e-6)
        errors.append(here)
    assert errors[0] > errors[1] > errors[2] > 0  # measured 7.08, 2.06, 0.057 px at 6, 10, 16 control points


def test_a_loop_retracing_a_line_is_fitted_though_it_stops_dead_at_its_ends():
    """Out along a line and back, closed (a needle): the curve's speed at the turning points
    is 0 (measured 2.7e-19 px² per unit t at one), which the parameter correction must not
    divide by; through the four points all the same."""
    needle = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [10.0, 0.0]])
    fit = fit_fixed(needle, 4, closed=True)
    assert fit.max_error < 1e-3  # measured 9.0e-5 px
    np.testing.assert_allclose(fit.t, [0.0, 0.25, 0.5, 0.75], atol=1e-5)


def test_across_a_gap_in_the_data_the_curve_does_not_depend_on_how_densely_the_rest_is_sampled():
    """Two arcs of a circle with a gap between them that several knot spans see no data in:
    the smoothing penalty alone bridges the gap, and its weight grows with the data per
    control point, so sampling the arcs twice as densely leaves the bridge where it was (a
    fixed weight moves it 0.78 px, one falling with the density 0.89 px)."""
    t = np.linspace(0.0, 1.0, 4000)
    curves = []
    for n in (120, 240, 480):
        arcs = _circle(np.r_[np.linspace(0.0, 0.6, n), np.linspace(2.4, 3.0, n)])
        curves.append(bspline.evaluate(fit_fixed(arcs, 16).ctrl, t))
    assert np.abs(curves[0] - curves[1]).max() < 0.5  # measured 0.385 px
    assert np.abs(curves[1] - curves[2]).max() < 0.3  # measured 0.218 px


def test_a_trace_of_fewer_points_than_the_smoothing_window_keeps_its_own_chord_lengths():
    """Smoothing before measuring chord lengths is for pixel staircases; a short trace (3 or
    4 points) is parameterized by its own chords, and the curve passes through its points."""
    line = fit_points(np.array([[0.0, 0.0], [10.0, 0.0], [30.0, 0.0]]))
    np.testing.assert_allclose(line.t, [0.0, 1 / 3, 1.0], atol=1e-9)
    step = fit_points(np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 10.0], [30.0, 10.0]]))
    chords = np.cumsum([0.0, 10.0, 10 * np.sqrt(2), 10.0])
    np.testing.assert_allclose(step.t, chords / chords[-1], atol=1e-5)  # measured 2.8e-6: the correction step
    assert line.max_error < 1e-9 and step.max_error < 1e-3  # measured 0 and 4.3e-4 px


def _along_curve_move(fit, values, count):
    """The companion error by its definition (:attr:`SplineFit.companion_errors`), computed
    here without the fit's code: refit the companion with twice the control points on the
    fit's parameters (plain least squares, end values held), project the change on the finer
    companion's tangent (a parameter shift), times the image curve's speed; RMS."""
    t = fit.t
    design = bspline.design_matrix(t, 2 * count).toarray()
    finer = np.zeros((2 * count, values.shape[1]))
    finer[0], finer[-1] = values[0], values[-1]
    finer[1:-1] = np.linalg.lstsq(design[:, 1:-1], values - design[:, [0, -1]] @ finer[[0, -1]], rcond=None)[0]
    change = bspline.evaluate(fit.companions[0], t) - bspline.evaluate(finer, t)
    tangent = bspline.evaluate(finer, t, derivative=1)
    shift = np.einsum("ij,ij->i", change, tangent) / np.einsum("ij,ij->i", tangent, tangent)
    return float(np.sqrt(np.mean((shift * np.linalg.norm(bspline.evaluate(fit.ctrl, t, derivative=1), axis=1)) ** 2)))


def test_the_companion_error_is_the_along_curve_move_when_refitted_with_twice_the_control_points():
    """Against that definition, for companions whose speed along the curve varies (u = s²)."""
    angles = np.linspace(0.0, np.pi, 300)
    half = _circle(angles)
    s = angles / np.pi
    for companion in (np.stack([s, np.sin(3 * angles) ** 2, np.cos(angles)], axis=1), np.stack([s**2, np.sin(2 * angles)], axis=1)):
        for count in (6, 10, 16):
            fit = fit_fixed(half, count, companions=[companion])
            # an open fit's companions hold their end values, as its image curve holds its end points
            np.testing.assert_allclose(bspline.evaluate(fit.companions[0], [0.0, 1.0]), companion[[0, -1]], atol=1e-12)
            # measured within 7e-5 of it (the fit's tiny smoothing penalty): 7.08 ... 0.0063 px
            assert fit.companion_errors[0] == pytest.approx(_along_curve_move(fit, companion, count), rel=1e-3)


def test_a_tiny_loop_drawn_twice_is_parameterized_by_its_raw_points():
    """A pentagon 3 px across traced twice round, closed: the 5-point smoothing before the
    chord lengths averages every point to its centre, so the raw points' chords are used."""
    angles = np.linspace(0.0, 2 * np.pi, 5, endpoint=False)
    twice = np.tile(_circle(angles, centre=(10.0, 10.0), radius=3.0), (2, 1))
    fit = fit_points(twice, closed=True)
    np.testing.assert_allclose(fit.t, np.arange(10) / 10, atol=1e-9)  # measured 4e-16: equal chords
    assert fit.max_error <= 1.0  # measured 0.71 px


def test_a_constant_companion_moves_nowhere_and_costs_no_control_points():
    # a surface point that does not move along the curve (a constant st or P) has nothing to
    # represent: before its speed floor was set by its size, rounding noise over rounding noise
    # reported 190 px (st) and 6.3 px (P) and raised 7 control points to 21 and 48
    th = np.linspace(0, 1.4 * np.pi, 400)
    pts = np.round(np.c_[200 + 120 * np.cos(th), 200 + 120 * np.sin(th)] * 4) / 4
    alone = fit_points(pts)
    for constant in ([0.5, 0.25], [1.0, 2.0, 3.0], [0.0, 0.0]):
        fit = fit_points(pts, companions=[np.tile(constant, (len(pts), 1))])
        assert fit.ctrl.shape == alone.ctrl.shape and fit.companion_errors[0] < 1e-6, (constant, fit.companion_errors)


@pytest.mark.parametrize("closed", [False, True])
def test_many_control_points_are_solved_as_a_band_to_what_the_dense_solve_gives(closed, monkeypatch):
    """Above ``_DENSE_UP_TO`` control points the normal equations are solved as a band
    (open) or by sparse LU (closed): the control points are those of the dense LU solve, on
    exact samples of a circle with 240 (closed) or 160 (open) control points."""
    from celtex.nodes import fit as fit_module

    points = _circle(np.linspace(0.0, 2 * np.pi, 1200, endpoint=False) if closed else np.linspace(0.0, np.pi, 800))
    count = 240 if closed else 160
    assert count > fit_module._DENSE_UP_TO
    banded = fit_fixed(points, count, closed=closed)
    monkeypatch.setattr(fit_module, "_DENSE_UP_TO", 10**6)
    dense = fit_fixed(points, count, closed=closed)
    np.testing.assert_allclose(banded.ctrl, dense.ctrl, atol=1e-9)  # measured 5.8e-13 and 5.3e-13 px apart
    assert banded.max_error < (5e-4 if not closed else 1e-7)  # measured 3.0e-4 px (open, near the ends), 3.3e-8 (closed)
