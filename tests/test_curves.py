"""B-spline evaluation and the marker/chain types, checked independently (their USD form:
test_markers_layer.py)."""

import numpy as np
import pytest

from celtex.nodes import bspline
from celtex.nodes.curves import Chain, MarkerCurve


@pytest.fixture
def rng():
    return np.random.default_rng(7)


@pytest.mark.parametrize("closed", [False, True])
def test_design_matrix_is_a_partition_of_unity_with_four_nonzeros(closed):
    t = np.linspace(0, 1, 101)
    B = bspline.design_matrix(t, 9, closed=closed)
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(np.diff(B.indptr) <= 4)
    assert np.all(B.toarray() >= -1e-15)


def test_open_spline_interpolates_its_end_control_points(rng):
    ctrl = rng.uniform(size=(7, 2))
    ends = bspline.evaluate(ctrl, [0.0, 1.0])
    np.testing.assert_allclose(ends, ctrl[[0, -1]], atol=1e-12)


def test_closed_spline_is_c2_across_the_seam(rng):
    ctrl = rng.uniform(size=(6, 2))
    for order in (0, 1, 2):
        at0 = bspline.evaluate(ctrl, [0.0], closed=True, derivative=order)
        at1 = bspline.evaluate(ctrl, [1.0], closed=True, derivative=order)
        np.testing.assert_allclose(at0, at1, atol=1e-9)


@pytest.mark.parametrize("closed", [False, True])
def test_derivative_matches_finite_differences(rng, closed):
    ctrl = rng.uniform(size=(8, 2))
    t = np.linspace(0.05, 0.95, 19)
    h = 1e-6
    numeric = (bspline.evaluate(ctrl, t + h, closed=closed) - bspline.evaluate(ctrl, t - h, closed=closed)) / (2 * h)
    np.testing.assert_allclose(bspline.evaluate(ctrl, t, closed=closed, derivative=1), numeric, atol=1e-5)


def test_uniform_spline_reproduces_a_straight_line_at_uniform_speed():
    # control points evenly spread on a line for the clamped knots' Greville abscissae
    k = 7
    kv = bspline.knots(k)
    greville = np.array([kv[i + 1 : i + 4].mean() for i in range(k)])
    ctrl = np.stack([100 * greville, 50 * greville], axis=1)
    t = np.linspace(0, 1, 33)
    np.testing.assert_allclose(bspline.evaluate(ctrl, t), np.stack([100 * t, 50 * t], axis=1), atol=1e-10)


def test_chord_length_parameters():
    pts = np.array([[0, 0], [3, 0], [3, 4]], dtype=float)
    np.testing.assert_allclose(bspline.chord_length_parameters(pts), [0, 3 / 7, 1])
    np.testing.assert_allclose(bspline.chord_length_parameters(pts, closed=True), [0, 3 / 12, 7 / 12])
    with pytest.raises(ValueError, match="zero length"):
        bspline.chord_length_parameters(np.zeros((3, 2)))


def test_too_few_control_points_is_refused():
    with pytest.raises(ValueError, match="at least 4"):
        bspline.knots(3)
    with pytest.raises(ValueError, match="at least 3"):
        bspline.knots(2, closed=True)


def test_bad_marker_and_chain_data_are_refused():
    with pytest.raises(ValueError, match="at least 4 control points"):
        MarkerCurve(label="drawing", closed=False, xy=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="NaN"):
        MarkerCurve(label="drawing", closed=False, xy=[[0, 0], [1, np.nan], [2, 0], [3, 0]])
    with pytest.raises(ValueError, match="one row per control point"):
        MarkerCurve(label="silhouette", closed=False, xy=np.zeros((4, 2)), st=np.zeros((5, 2)))
    with pytest.raises(ValueError, match="closed"):
        MarkerCurve(label="silhouette", closed=False, xy=np.zeros((4, 2)), st=np.zeros((4, 2)), st_wrap=(1, 0))
    with pytest.raises(ValueError, match="label"):
        Chain(label="crease", closed=False, xy=np.zeros((2, 2)), st=np.zeros((2, 2)), P=np.zeros((2, 3)), texture_id=1)
    with pytest.raises(ValueError, match="one row per point"):
        Chain(label="silhouette", closed=False, xy=np.zeros((2, 2)), st=np.zeros((3, 2)), P=np.zeros((2, 3)), texture_id=1)
    with pytest.raises(ValueError, match="must lie in"):
        MarkerCurve(label="drawing", closed=False, xy=np.zeros((4, 2))).evaluate([1.5])
