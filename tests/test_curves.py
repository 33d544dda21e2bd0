"""B-spline evaluation, marker/chain types and their USD form, checked independently.

The NURBS written to USD are evaluated here by a plain de Boor recursion over the file's own
knots and points — an implementation independent of scipy's — and must equal the in-memory
marker; the round trip through a stage must give back the same curves.
"""

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from celtex.nodes import bspline
from celtex.nodes.curves import Chain, MarkerCurve, read_chains, read_markers, write_chains, write_markers


def de_boor(knots: np.ndarray, points: np.ndarray, t: float, degree: int = 3) -> np.ndarray:
    """Textbook de Boor evaluation of a B-spline at ``t`` (clamped to the knot domain)."""
    n = len(points)
    lo, hi = knots[degree], knots[n]
    t = min(max(t, lo), hi)
    k = int(np.searchsorted(knots, t, side="right") - 1)
    k = min(max(k, degree), n - 1)
    d = [points[j + k - degree].astype(np.float64) for j in range(degree + 1)]
    for r in range(1, degree + 1):
        for j in range(degree, r - 1, -1):
            left = knots[j + k - degree]
            right = knots[j + 1 + k - r]
            alpha = (t - left) / (right - left)
            d[j] = (1.0 - alpha) * d[j - 1] + alpha * d[j]
    return d[degree]


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def _marker(rng, k, closed, **kw):
    return MarkerCurve(label="silhouette", closed=closed, xy=rng.uniform(0, 500, (k, 2)),
                       st=rng.uniform(0, 1, (k, 2)), P=rng.normal(size=(k, 3)), texture_id=1, **kw)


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


@pytest.mark.parametrize("closed", [False, True])
def test_written_nurbs_evaluated_by_de_boor_equals_the_marker(rng, closed):
    marker = _marker(rng, 9, closed, st_wrap=(1, 0) if closed else (0, 0))
    stage = Usd.Stage.CreateInMemory()
    (path,) = write_markers(stage, "/Markers", [marker])
    curves = UsdGeom.NurbsCurves(stage.GetPrimAtPath(path))
    assert list(curves.GetOrderAttr().Get()) == [4]
    knots = np.asarray(curves.GetKnotsAttr().Get())
    points = np.asarray(curves.GetPointsAttr().Get(), dtype=np.float64)[:, :2]
    st = np.asarray(UsdGeom.PrimvarsAPI(curves).GetPrimvar("st").Get(), dtype=np.float64)
    assert UsdGeom.PrimvarsAPI(curves).GetPrimvar("st").GetInterpolation() == UsdGeom.Tokens.vertex
    assert len(knots) == len(points) + 4
    if closed:
        # USD's periodic form: knot[0] = knot[1] - (knot[-2] - knot[-3]), last CVs repeat the first
        assert knots[0] == pytest.approx(knots[1] - (knots[-2] - knots[-3]))
        assert knots[-1] == pytest.approx(knots[-2] + (knots[2] - knots[1]))
        np.testing.assert_array_equal(points[-3:], points[:3])
    else:
        assert knots[0] == knots[1] == knots[2] == knots[3] == 0 and knots[-1] == knots[-4] == 1
    for t in np.linspace(0, 1, 23):
        np.testing.assert_allclose(de_boor(knots, points, t), marker.evaluate([t])[0], atol=1e-9)
        # the st companion lives on the same parameter; a closed one carries its winding
        np.testing.assert_allclose(de_boor(knots, st, t), marker.evaluate_st([t])[0], atol=1e-6)


@pytest.mark.parametrize("closed", [False, True])
def test_marker_round_trip_through_usd(rng, closed, tmp_path):
    markers = [_marker(rng, 6, closed, st_wrap=(0, 1) if closed else (0, 0)),
               MarkerCurve(label="drawing", closed=closed, xy=rng.uniform(0, 99, (5, 2)))]
    stage = Usd.Stage.CreateNew(str(tmp_path / "markers.usda"))
    write_markers(stage, "/Markers", markers)
    stage.Save()
    back = read_markers(Usd.Stage.Open(str(tmp_path / "markers.usda")), "/Markers")
    assert [m.label for m in back] == ["silhouette", "drawing"]
    t = np.linspace(0, 1, 57)
    for a, b in zip(markers, back):
        assert b.closed == closed and b.texture_id == a.texture_id
        np.testing.assert_allclose(b.evaluate(t), a.evaluate(t), atol=1e-9)
        np.testing.assert_allclose(b.tangent(t), a.tangent(t), atol=1e-9)
        np.testing.assert_array_equal(b.st_wrap, a.st_wrap)
        if a.st is not None:
            np.testing.assert_allclose(b.evaluate_st(t), a.evaluate_st(t), atol=1e-9)
            np.testing.assert_allclose(b.evaluate_P(t), a.evaluate_P(t), atol=1e-9)
        else:
            assert b.st is None and b.P is None


def test_chain_round_trip_through_usd(rng):
    chains = [
        Chain(label="border:v1", closed=False, xy=rng.integers(0, 50, (9, 2)), st=rng.uniform(size=(9, 2)).astype(np.float32),
              P=rng.normal(size=(9, 3)).astype(np.float32), texture_id=2),
        Chain(label="silhouette", closed=True, xy=[[0, 0], [1, 0], [1, 1], [0, 1]], st=np.zeros((4, 2)),
              P=np.zeros((4, 3)), texture_id=1),
    ]
    stage = Usd.Stage.CreateInMemory()
    paths = write_chains(stage, "/Chains", chains)
    first = UsdGeom.BasisCurves(stage.GetPrimAtPath(paths[0]))
    assert first.GetTypeAttr().Get() == "linear" and first.GetWrapAttr().Get() == "nonperiodic"
    assert UsdGeom.BasisCurves(stage.GetPrimAtPath(paths[1])).GetWrapAttr().Get() == "periodic"
    back = read_chains(stage, "/Chains")
    for a, b in zip(chains, back):
        assert (a.label, a.closed, a.texture_id) == (b.label, b.closed, b.texture_id)
        np.testing.assert_array_equal(a.xy, b.xy)
        np.testing.assert_array_equal(a.st, b.st)
        np.testing.assert_array_equal(a.P, b.P)


def test_reader_refuses_non_uniform_knots(rng):
    stage = Usd.Stage.CreateInMemory()
    (path,) = write_markers(stage, "/Markers", [_marker(rng, 6, False)])
    curves = UsdGeom.NurbsCurves(stage.GetPrimAtPath(path))
    curves.GetKnotsAttr().Set([0, 0, 0, 0, 0.2, 0.7, 1, 1, 1, 1])
    with pytest.raises(ValueError, match="uniform"):
        read_markers(stage, "/Markers")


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
