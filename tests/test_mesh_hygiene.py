"""Mesh hygiene (issue 12 item 8, issue 11's concave faces): coincident points are one point
for topology, a pole on or near the outline leaves the silhouette closed, concave faces are
triangulated to their true shape and self-crossing ones refused.

The sphere here is the one a DCC exports as a plain (n_u + 1) x (n_v + 1) grid of quads:
its poles are rings of repeated points and its seam a repeated column, all separate USD
points, read through :func:`celtex.nodes.mesh.mesh_from_usd` as a user's would be.
"""

from dataclasses import replace

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, Vt
from scipy.spatial import cKDTree

from celtex.nodes.camera import look_at_camera
from celtex.nodes.mesh import MeshError, TriMesh, border_labels, grid_patch, mesh_from_usd, triangulate, weld_points
from celtex.nodes.silhouette import find_chains
from celtex.nodes.uv_render import render_uv_image


def _define_mesh(stage, path, points, counts, indices, st, *, periodic_u=False):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.asarray(counts, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(indices, np.int32)))
    primvar = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
    primvar.Set(Vt.Vec2fArray.FromNumpy(np.asarray(st, np.float32)))
    if periodic_u:
        mesh.GetPrim().CreateAttribute("celtex:periodicU", Sdf.ValueTypeNames.Bool, custom=True).Set(True)
    return mesh_from_usd(mesh.GetPrim(), Usd.TimeCode.Default())


def grid_sphere(n_u, n_v, *, tilt_deg=0.0, radii=(1.0, 1.0, 1.0)) -> TriMesh:
    """An ellipsoid as a plain quad grid: poles on the y axis stored as rings of n_u + 1
    repeated points, the seam u = 0 = 1 as a repeated column; tipped about x by ``tilt_deg``
    (at 0 both poles lie on the outline seen from +z, at 90 one faces the camera)."""
    u, v = np.meshgrid(np.arange(n_u + 1) / n_u, np.arange(n_v + 1) / n_v)
    theta, phi = 2 * np.pi * u.ravel(), np.pi * v.ravel()
    points = np.stack([np.sin(phi) * np.sin(theta), -np.cos(phi), np.sin(phi) * np.cos(theta)], 1) * radii
    a = np.radians(tilt_deg)
    points = points @ np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]).T
    row = n_u + 1
    i, j = (g.ravel() for g in np.meshgrid(np.arange(n_u), np.arange(n_v)))
    quads = np.stack([j * row + i, j * row + i + 1, (j + 1) * row + i + 1, (j + 1) * row + i], 1)
    return _define_mesh(Usd.Stage.CreateInMemory(), "/Sphere", points, np.full(len(quads), 4), quads.ravel(),
                        np.stack([u.ravel(), v.ravel()], 1), periodic_u=True)


def one_polygon_edges(mesh: TriMesh, point_of_vertex: np.ndarray) -> int:
    """How many edges lie on just one triangle, with vertices identified by ``point_of_vertex``."""
    tri = point_of_vertex[mesh.triangles]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 2] != tri[:, 0])]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.count_nonzero(counts == 1))


def test_a_grid_sphere_with_ring_poles_has_no_border():
    sphere = grid_sphere(32, 16)
    # in USD's own point topology the pole rings and the seam are edges of one polygon ...
    assert one_polygon_edges(sphere, sphere.source_point) == 2 * 32 + 2 * 16
    # ... welded, none is: the sphere has no border kind at all
    assert one_polygon_edges(sphere, weld_points(sphere.points)[1]) == 0
    assert border_labels(sphere) == ()


def test_weld_points_merges_only_coincident_points():
    rng = np.random.default_rng(3)
    points = rng.uniform(-1, 1, (200, 3))
    ring = np.repeat([[0.0, 1.0, 0.0]], 9, axis=0) + rng.normal(0, 1e-8, (9, 3))  # a pole, float32-rounded
    near = np.array([[0.5, 0.5, 1.0 + 1e-4]])
    welded, index = weld_points(np.concatenate([points, ring, [[0.5, 0.5, 1.0]], near]))
    assert len(welded) == 200 + 1 + 2  # the ring is one point; 1e-4 apart (3e-5 of the size) stay two
    assert np.all(index[200:209] == index[200])


def test_a_sheet_keeps_its_borders_unless_its_edges_coincide():
    assert border_labels(grid_patch(2.0, 1.0, 8, 4)) == ("border:u0", "border:u1", "border:v0", "border:v1")
    # a tube rolled from a grid: the last column repeats the first (closed), or stops short of it
    n_u, n_v = 16, 4
    for gap, expected in ((0.0, ("border:v0", "border:v1")),
                          (0.01, ("border:u0", "border:u1", "border:v0", "border:v1"))):
        u, v = np.meshgrid(np.arange(n_u + 1) / n_u, np.arange(n_v + 1) / n_v)
        angle = 2 * np.pi * (1 - gap) * u.ravel()
        points = np.stack([np.cos(angle), v.ravel(), np.sin(angle)], 1)
        row = n_u + 1
        i, j = (g.ravel() for g in np.meshgrid(np.arange(n_u), np.arange(n_v)))
        quads = np.stack([j * row + i, j * row + i + 1, (j + 1) * row + i + 1, (j + 1) * row + i], 1)
        tube = _define_mesh(Usd.Stage.CreateInMemory(), "/Tube", points, np.full(len(quads), 4), quads.ravel(),
                            np.stack([u.ravel(), v.ravel()], 1))
        assert border_labels(tube) == expected


# (n_u, n_v, radii, camera distance, pole tilt). At 0 degrees both poles lie on the outline,
# at 10-28 one sits within a few pixels of it, at 80-90 one faces the camera. Before welding,
# 10 and 15 gave border:v0/v1 chains; before the outline-sliver and pole links, 17, 28 and 80
# (facets seen edge-on at the limb) and the ellipsoid (a pole exactly on its outline) gave open
# silhouettes.
POLE_CASES = [
    (32, 16, (1, 1, 1), 6, 0), (32, 16, (1, 1, 1), 6, 10), (32, 16, (1, 1, 1), 6, 15),
    (32, 16, (1, 1, 1), 6, 17), (32, 16, (1, 1, 1), 6, 28), (32, 16, (1, 1, 1), 6, 80),
    (32, 16, (1, 1, 1), 6, 90), (16, 8, (1, 1, 1), 6, 24), (24, 12, (0.7, 1.5, 0.9), 20, 15),
]


@pytest.mark.parametrize("n_u, n_v, radii, distance, tilt", POLE_CASES)
def test_a_ring_pole_sphere_has_one_closed_silhouette_wherever_its_pole_is(n_u, n_v, radii, distance, tilt):
    sphere = grid_sphere(n_u, n_v, tilt_deg=tilt, radii=radii)
    camera = look_at_camera((0, 0, distance), (0, 0, 0), vertical_fov_deg=30, width=512, height=512)
    uv = render_uv_image(sphere, camera)
    chains = find_chains(uv, periodic=(sphere.periodic_u, sphere.periodic_v), borders=border_labels(sphere))
    assert [(c.label, c.closed) for c in chains] == [("silhouette", True)]
    xy = chains[0].xy  # the closed staircase encloses exactly the covered pixels
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    assert area == -np.count_nonzero(uv["id"])


@pytest.mark.parametrize("tilt", [0, 80])
def test_the_outlines_of_two_spheres_are_never_joined(tilt):
    # one texture id for both: the links across a pole must not run from one onto the other,
    # whether they stand apart or one hides part of the other
    camera = look_at_camera((0, 0, 8), (0, 0, 0), vertical_fov_deg=40, width=512, height=512)
    for centres, closed in ((([-1.6, 0, 0.3], [1.6, 0, -0.3]), [True, True]),
                            (([-0.9, 0, 0.5], [0.9, 0, -0.5]), [False, False, False])):
        spheres = [grid_sphere(32, 16, tilt_deg=tilt + 7 * k) for k in range(2)]
        spheres = [replace(s, points=s.points + c) for s, c in zip(spheres, centres)]
        chains = find_chains(render_uv_image([(s, 1) for s in spheres], camera), periodic=(True, False), borders=())
        assert sorted(c.closed for c in chains) == closed
        for chain in chains:
            on = [np.all(np.abs(np.linalg.norm(chain.P - c, axis=1) - 1) < 0.05) for c in centres]
            assert sum(on) == 1  # every chain's surface points lie on one sphere


def _outline_of_sphere(camera, radius: float, eye: np.ndarray, samples: int = 20000) -> np.ndarray:
    """The analytic outline of a sphere about the origin seen from ``eye``: the projection (a
    conic) of its circle of tangency, |X| = r and X . (X - eye) = 0, densely sampled."""
    d = np.linalg.norm(eye)
    axis = eye / d
    centre = axis * radius ** 2 / d
    rho = radius * np.sqrt(1 - (radius / d) ** 2)
    e1 = np.cross(axis, [0.0, 1.0, 0.3])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    t = np.linspace(0, 2 * np.pi, samples, endpoint=False)[:, None]
    xy, _ = camera.project(centre + rho * (np.cos(t) * e1 + np.sin(t) * e2))
    return xy


@pytest.mark.parametrize("tilt", [0, 15, 90])
def test_the_silhouette_of_a_ring_pole_sphere_lies_on_its_analytic_conic(tilt):
    eye = np.array([0.0, 0.0, 6.0])
    camera = look_at_camera(eye, (0, 0, 0), vertical_fov_deg=30, width=512, height=512)
    sphere = grid_sphere(128, 64, tilt_deg=tilt)  # facets sag under 0.2 px at this size
    (chain,) = find_chains(render_uv_image(sphere, camera), periodic=(True, False), borders=border_labels(sphere))
    distance, _ = cKDTree(_outline_of_sphere(camera, 1.0, eye)).query(chain.xy)
    # pixel corners of the staircase around the covered pixel centres: half a pixel off the
    # conic on average, never more than a corner's diagonal (plus the facets' sag)
    assert chain.closed
    assert distance.mean() < 0.4  # measured 0.327, 0.326, 0.328
    assert distance.max() < 0.8  # measured 0.717, 0.717, 0.742


# An L-shaped face in the z = 0 plane, wound counter-clockwise seen from +z and starting at a
# corner from which a fan would cover the notch (1, 2) x (1, 2): its area is 3, not 3.5.
L_SHAPE = np.array([[2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0], [0, 0, 0]], float)


def test_a_concave_face_is_triangulated_to_its_own_area_and_winding():
    corners, faces = triangulate(L_SHAPE, np.array([6]), np.arange(6))
    assert np.all(faces == 0) and len(corners) == 4
    a, b, c = (L_SHAPE[corners[:, k]] for k in range(3))
    signed = np.cross(b - a, c - a)[:, 2] / 2
    assert np.all(signed > 0)  # every triangle wound as the face is
    assert np.isclose(signed.sum(), 3.0)
    # the fan from corner 0 would not: it covers the notch twice over
    fan = np.array([[0, k, k + 1] for k in range(1, 5)])
    fa, fb, fc = (L_SHAPE[fan[:, k]] for k in range(3))
    assert not np.all(np.cross(fb - fa, fc - fa)[:, 2] > 0)


def test_convex_faces_keep_their_fan():
    pentagon = np.array([[np.cos(t), np.sin(t), 0.0] for t in np.linspace(0, 2 * np.pi, 5, endpoint=False)])
    corners, faces = triangulate(pentagon, np.array([5]), np.arange(5))
    np.testing.assert_array_equal(corners, [[0, 1, 2], [0, 2, 3], [0, 3, 4]])


def test_an_l_shaped_face_renders_its_own_coverage():
    st = L_SHAPE[:, :2] / 2
    stage = Usd.Stage.CreateInMemory()
    mesh = _define_mesh(stage, "/L", L_SHAPE - [1, 1, 0], [6], np.arange(6), st)
    camera = look_at_camera((0, 0, 5), (0, 0, 0), vertical_fov_deg=40, width=256, height=256)
    uv = render_uv_image(mesh, camera)
    covered = uv["id"] > 0
    # analytic: the L projected (a plane facing the camera projects by one scale), tested at
    # every pixel centre: the square (0, 2)^2 less the notch (1, 2)^2, in the mesh's frame
    cols, rows = np.meshgrid(np.arange(256) + 0.5, np.arange(256) + 0.5)
    world = camera.unproject(np.column_stack([cols.ravel(), rows.ravel()]), np.full(256 * 256, 5.0)) + [1, 1, 0]
    x, y = world[:, 0].reshape(256, 256), world[:, 1].reshape(256, 256)
    inside = (x > 0) & (x < 2) & (y > 0) & (y < 2) & ~((x > 1) & (y > 1))
    scale = 256 / (2 * 5 * np.tan(np.radians(20)))  # px per world unit at the plane
    # the area to within a pixel along the perimeter (8 units); a fan would add the notch, 1 unit²
    assert abs(covered.sum() - 3.0 * scale ** 2) < 8 * scale  # measured 141 px of 14841; 1 unit² is 4947
    assert np.count_nonzero(covered != inside) == 0  # measured 0 (no edge passes a pixel centre)
    # and the uv-image interpolates st over the true shape
    np.testing.assert_allclose(uv["u"][covered], x[covered] / 2, atol=1e-5)  # measured 9e-8


def test_a_self_crossing_face_is_refused_naming_prim_and_face():
    bow_tie = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [3, 0, 0], [3, 1, 0], [2, 1, 0]], float)
    stage = Usd.Stage.CreateInMemory()
    with pytest.raises(MeshError, match=r"/Bow: face 1 \(4 corners\) is not a simple polygon"):
        _define_mesh(stage, "/Bow", bow_tie, [3, 4], [0, 1, 3, 2, 5, 4, 6], np.zeros((7, 2)))
