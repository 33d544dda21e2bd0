"""Ghostbusting (§4.3): markers that cross on the model are split and trimmed, markers that
cross only in the image stay. Markers are built on analytic planes seen obliquely: the image
curve is the projection of surface points, the st companion their parameters."""

import numpy as np
import pytest
from analytic_surfaces import Rectangle, Sphere
from scipy.spatial import cKDTree

from celtex.nodes.camera import look_at_camera
from celtex.nodes.curves import MarkerCurve
from celtex.nodes.fit import fit_points
from celtex.nodes.ghostbust import find_crossings, ghostbust

CAMERA = look_at_camera((1.5, -4.0, 3.0), (0.3, 0.2, 0), (0, 0, 1), vertical_fov_deg=40, width=512, height=512)
PLANE = Rectangle((-1, -0.7, 0), (2.2, 0, 0.3), (0.3, 1.6, 0))
EYE = np.array([1.5, -4.0, 3.0])
# another patch, halfway to the camera: PLANE scaled about the eye, so it projects onto PLANE
FRONT = Rectangle(tuple(EYE + 0.5 * (np.array(PLANE.origin) - EYE)), tuple(0.5 * np.array(PLANE.edge_u)),
                  tuple(0.5 * np.array(PLANE.edge_v)))


def marker_on(surface, st, *, label="silhouette", texture_id=1, closed=False, camera=CAMERA, st_wrap=None):
    """A model marker along surface parameters ``st`` (N, 2): image = projection, exact companions."""
    st = np.asarray(st, dtype=np.float64)
    P = surface.point(np.mod(st[:, 0], 1.0), st[:, 1])
    xy, _ = camera.project(P)
    fit = fit_points(xy, closed=closed, max_error=0.05, companions=(st, P), companion_wraps=(st_wrap, None))
    st_ctrl, p_ctrl = fit.companions
    return MarkerCurve(label=label, closed=closed, xy=fit.ctrl, st=st_ctrl, P=p_ctrl, texture_id=texture_id,
                       st_wrap=st_wrap if st_wrap is not None else (0, 0))


def line(a, b, n=200):
    s = np.linspace(0, 1, n)[:, None]
    return (1 - s) * np.asarray(a, float) + s * np.asarray(b, float)


def image_of(surface, u, v):
    return CAMERA.project(surface.point(np.array([u]), np.array([v])))[0][0]


def dense(marker, n=4000):
    return marker.sample(n)


def length(marker):
    pts = dense(marker)
    return np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()


def test_crossing_is_found_where_the_projected_lines_meet():
    a = marker_on(PLANE, line((0.1, 0.5), (0.9, 0.5)))
    b = marker_on(PLANE, line((0.5, 0.1), (0.5, 0.9)))
    (crossing,) = find_crossings([a, b])
    np.testing.assert_allclose(crossing.xy, image_of(PLANE, 0.5, 0.5), atol=0.05)
    np.testing.assert_allclose(a.evaluate_st([crossing.t_i])[0], [0.5, 0.5], atol=1e-3)
    np.testing.assert_allclose(b.evaluate_st([crossing.t_j])[0], [0.5, 0.5], atol=1e-3)


def test_markers_crossing_on_the_model_are_split_and_trimmed():
    a = marker_on(PLANE, line((0.1, 0.5), (0.9, 0.5)))
    b = marker_on(PLANE, line((0.5, 0.1), (0.5, 0.9)), label="border:u0")
    trim = 4.0
    pieces = ghostbust([a, b], trim=trim)
    assert [p.label for p in pieces] == ["silhouette", "silhouette", "border:u0", "border:u0"]
    assert not any(p.closed for p in pieces)
    assert find_crossings(pieces) == []
    centre = image_of(PLANE, 0.5, 0.5)
    for piece, original in zip(pieces, [a, a, b, b]):
        pts = dense(piece)
        # trimmed: nothing within `trim` px of the crossing, and one end about `trim` from it
        gap = np.linalg.norm(pts - centre, axis=1)
        assert gap.min() == pytest.approx(trim, abs=0.3)
        # each piece is a stretch of the original curve, refitted closely
        assert cKDTree(dense(original, 20000)).query(pts)[0].max() < 0.15
        # and its st still names the surface points it lies on
        st = piece.evaluate_st(np.linspace(0, 1, 200))
        projected, _ = CAMERA.project(PLANE.point(st[:, 0], st[:, 1]))
        assert np.max(np.linalg.norm(projected - piece.evaluate(np.linspace(0, 1, 200)), axis=1)) < 0.2
    assert length(pieces[0]) + length(pieces[1]) == pytest.approx(length(a) - 2 * trim, abs=0.5)


def test_markers_crossing_only_in_the_image_are_untouched():
    a = marker_on(PLANE, line((0.1, 0.5), (0.9, 0.5)))
    # a marker on a nearer patch of the same model, far away in parameter space
    c = marker_on(FRONT, line((0.5, 0.1), (0.5, 0.9)))
    c_far = MarkerCurve(label=c.label, closed=False, xy=c.xy, st=c.st * 0.1 + [0.0, 0.9], P=c.P, texture_id=1)
    assert len(find_crossings([a, c_far])) == 1  # they do cross in the image
    out = ghostbust([a, c_far])
    assert len(out) == 2 and out[0] is a and out[1] is c_far
    # close in st but on another model (texture id) is benign too
    other_model = MarkerCurve(label="silhouette", closed=False, xy=c.xy, st=np.full_like(c.st, 0.5), P=c.P, texture_id=2)
    out = ghostbust([a, other_model])
    assert out[0] is a and out[1] is other_model


def test_a_closed_marker_crossed_twice_on_the_model():
    angle = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = marker_on(PLANE, np.stack([0.5 + 0.2 * np.cos(angle), 0.5 + 0.2 * np.sin(angle)], axis=1), closed=True)
    a = marker_on(PLANE, line((0.1, 0.5), (0.9, 0.5)))
    assert len(find_crossings([ring, a])) == 2
    out = ghostbust([ring, a], trim=3.0)
    assert len(out) == 5  # the ring in two pieces, the line in three
    ring_pieces = out[:2]
    assert find_crossings(out) == []
    for u in (0.3, 0.7):
        centre = image_of(PLANE, u, 0.5)
        for piece in out:
            assert np.linalg.norm(dense(piece) - centre, axis=1).min() > 2.7
    assert all(not p.closed for p in ring_pieces)


def test_drawing_markers_are_refused():
    drawing = MarkerCurve(label="drawing", closed=False, xy=[[0, 0], [10, 0], [20, 0], [30, 0]])
    with pytest.raises(ValueError, match="model markers"):
        ghostbust([drawing])


def test_no_markers_no_crossings():
    assert ghostbust([]) == []
    assert find_crossings([]) == []


def test_a_loop_round_a_periodic_direction_is_opened_with_its_st_continuous():
    # a circle of latitude round a sphere seen from above its pole winds once in u
    camera = look_at_camera((0.5, -0.5, 6.0), (0, 0, 0), (0, 1, 0), vertical_fov_deg=30, width=512, height=512)
    sphere = Sphere((0, 0, 0), 1.0)
    u = np.linspace(0, 1, 400, endpoint=False)
    ring = marker_on(sphere, np.stack([u, np.full_like(u, 0.3)], axis=1), closed=True, camera=camera, st_wrap=(1, 0))
    meridian = marker_on(sphere, line((0.6, 0.05), (0.6, 0.45)), camera=camera)
    out = ghostbust([ring, meridian], periodic=sphere.periodic, trim=3.0)
    assert len(out) == 3 and not out[0].closed
    t = np.linspace(0, 1, 500)
    for piece in out:
        st = piece.evaluate_st(t)
        assert np.all(np.abs(np.diff(st[:, 0])) < 0.01)  # lifted: no jump at the seam u = 0 ≡ 1
        projected, _ = camera.project(sphere.point(np.mod(st[:, 0], 1.0), st[:, 1]))
        assert np.max(np.linalg.norm(projected - piece.evaluate(t), axis=1)) < 0.2
    # the opened ring runs the long way round, from one side of the cut to the other
    ends = out[0].evaluate_st([0.0, 1.0])
    assert ends[1, 0] - ends[0, 0] == pytest.approx(1.0, abs=0.05)
