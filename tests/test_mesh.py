"""TriMesh: builders against their analytic shapes, USD reading (transforms, seams, polygons)."""

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from celtex.nodes.mesh import MeshError, TriMesh, bent_sheet, grid_patch, mesh_from_usd, uv_sphere, write_usd_mesh


def signed_volume(mesh: TriMesh) -> float:
    """Volume enclosed by a closed mesh (divergence theorem); positive when faces point out."""
    a, b, c = (mesh.points[mesh.triangles[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def source_edge_counts(mesh: TriMesh) -> np.ndarray:
    """How many triangles share each undirected edge, in original-point terms."""
    tri = mesh.source_point[mesh.triangles]
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return counts


def test_uv_sphere_matches_its_analytic_parameterization():
    r, n_u, n_v = 2.0, 24, 12
    mesh = uv_sphere(r, n_u, n_v)
    assert np.allclose(np.linalg.norm(mesh.points, axis=1), r, rtol=1e-12)
    # invert x = r sin(pi v) sin(2 pi u), y = -r cos(pi v), z = r sin(pi v) cos(2 pi u)
    v = np.arccos(np.clip(-mesh.points[:, 1] / r, -1, 1)) / np.pi
    assert np.allclose(v, mesh.st[:, 1], atol=1e-12)
    ring = (mesh.st[:, 1] > 0) & (mesh.st[:, 1] < 1)
    u = np.mod(np.arctan2(mesh.points[ring, 0], mesh.points[ring, 2]) / (2 * np.pi), 1.0)
    circular_error = np.abs(np.mod(u - mesh.st[ring, 0] + 0.5, 1.0) - 0.5)  # u = 1 is u = 0
    assert circular_error.max() < 1e-12
    assert mesh.periodic_u and not mesh.periodic_v


def test_uv_sphere_is_closed_outward_and_split_only_at_seam_and_poles():
    r, n_u, n_v = 1.0, 32, 16
    mesh = uv_sphere(r, n_u, n_v)
    # closed: every original edge has exactly two triangles; outward: positive volume,
    # equal to the inscribed polyhedron's (below the sphere's, within the chord sag).
    assert np.all(source_edge_counts(mesh) == 2)
    volume = signed_volume(mesh)
    assert 0.97 * 4 / 3 * np.pi < volume < 4 / 3 * np.pi
    assert mesh.n_source_points == 2 + n_u * (n_v - 1)
    assert len(mesh.points) == 2 * n_u + (n_u + 1) * (n_v - 1)
    assert np.allclose(mesh.source_points()[mesh.source_point], mesh.points)
    # st is continuous per triangle: no triangle spans the seam (u jumps by < 1/n_u + eps)
    st = mesh.st[mesh.triangles]
    assert np.ptp(st[..., 0], axis=1).max() <= 1.0 / n_u + 1e-12


def test_grid_patch_is_the_rectangle_with_affine_st():
    mesh = grid_patch(4.0, 2.0, 8, 3)
    assert np.allclose(mesh.points[:, 0], (mesh.st[:, 0] - 0.5) * 4.0)
    assert np.allclose(mesh.points[:, 1], (mesh.st[:, 1] - 0.5) * 2.0)
    a, b, c = (mesh.points[mesh.triangles[:, k]] for k in range(3))
    normal_z = np.cross(b - a, c - a)[:, 2] / 2
    assert np.all(normal_z > 0)  # front faces +z
    assert np.isclose(normal_z.sum(), 8.0)
    assert np.array_equal(np.bincount(mesh.face_index), np.full(24, 2))


def test_bent_sheet_has_four_borders_and_two_silhouettes_from_the_front():
    n_u, n_v = 10, 60
    mesh = bent_sheet(2.0, 3.0, 1.0, n_u, n_v)
    assert np.allclose(mesh.points[mesh.st[:, 1] <= 0.5, 1], 0.0)  # the flat floor
    assert np.all(source_edge_counts(mesh) <= 2)
    counts = source_edge_counts(mesh)
    assert np.count_nonzero(counts == 1) == 2 * (n_u + n_v)  # the four borders
    # silhouette edges (one front- and one back-facing triangle) seen from in front, above
    eye = np.array([0.0, 0.6, 6.0])
    a, b, c = (mesh.points[mesh.triangles[:, k]] for k in range(3))
    front = np.einsum("ij,ij->i", np.cross(b - a, c - a), eye - a) > 0
    cell_front = front.reshape(-1, 2).all(axis=1).reshape(n_v, n_u)
    flips = np.flatnonzero(np.diff(cell_front[:, n_u // 2].astype(int)))
    assert len(flips) == 2  # the upper and the lower silhouette of the curl
    assert np.all(flips > n_v // 2)
    # the upper one near the roll's top, the lower one at its inner bottom: for a far eye
    # at the axis height, half a turn (r = 0.5 (1 - 0.5 / 2.25)) and a full turn in
    rows = mesh.points.reshape(n_v + 1, n_u + 1, 3)[flips + 1, n_u // 2]
    top, bottom = 0.5 + 0.5 * (1 - 0.5 / 2.25), 0.5 - 0.5 * (1 - 0.5 / 1.125)
    assert abs(rows[0, 1] - top) < 0.05 and abs(rows[1, 1] - bottom) < 0.05


def make_stage_mesh(stage, path, *, orientation=None):
    """A unit square (quad) plus a pentagon, with an indexed faceVarying st seam between them."""
    geom = UsdGeom.Mesh.Define(stage, path)
    points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2.5, 0.5, 0), (2, 1, 0)]
    geom.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    geom.CreateFaceVertexCountsAttr([4, 5])
    geom.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 1, 4, 5, 6, 2])
    if orientation:
        geom.CreateOrientationAttr(orientation)
    st = UsdGeom.PrimvarsAPI(geom).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    values = [(0, 0), (0.5, 0), (0.5, 1), (0, 1), (0.6, 0), (1, 0), (1, 0.5), (1, 1), (0.6, 1)]
    st.Set(Vt.Vec2fArray([Gf.Vec2f(*v) for v in values]))
    st.SetIndices(Vt.IntArray(list(range(9))))
    return geom


def test_mesh_from_usd_triangulates_splits_seams_and_applies_the_transform():
    stage = Usd.Stage.CreateInMemory()
    xform = UsdGeom.Xform.Define(stage, "/World")
    xform.AddTranslateOp().Set(Gf.Vec3d(10, 0, 0), 1.0)
    xform.GetOrderedXformOps()[0].Set(Gf.Vec3d(20, 0, 0), 2.0)
    xform.AddRotateZOp().Set(90.0)
    make_stage_mesh(stage, "/World/M")
    mesh = mesh_from_usd(stage.GetPrimAtPath("/World/M"), 2.0)
    assert len(mesh.triangles) == 2 + 3
    assert np.array_equal(mesh.face_index, [0, 0, 1, 1, 1])
    # points 1 and 2 carry two st values each (the seam): 7 points -> 9 vertices
    assert len(mesh.points) == 9 and mesh.n_source_points == 7
    assert np.array_equal(np.bincount(mesh.source_point), [1, 2, 2, 1, 1, 1, 1])
    # rotate 90 degrees about z, then translate by (20, 0, 0): (x, y) -> (20 - y, x)
    local = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2.5, 0.5, 0), (2, 1, 0)], float)
    expected = np.column_stack([20 - local[:, 1], local[:, 0], local[:, 2]])
    assert np.allclose(mesh.source_points(), expected, atol=1e-6)
    # every triangle's corners carry the st of their own face (no seam blending)
    st = mesh.st[mesh.triangles]
    assert np.all(st[:2, :, 0] <= 0.5) and np.all(st[2:, :, 0] >= 0.6)
    # counter-clockwise from +z (the default right-handed orientation, rotation keeps it)
    a, b, c = (mesh.points[mesh.triangles[:, k]] for k in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 2] > 0)
    total_area = np.linalg.norm(np.cross(b - a, c - a), axis=1).sum() / 2
    assert np.isclose(total_area, 1.0 + 1.0 + 0.25)


def test_mesh_from_usd_flips_left_handed_winding():
    stage = Usd.Stage.CreateInMemory()
    make_stage_mesh(stage, "/M", orientation=UsdGeom.Tokens.leftHanded)
    mesh = mesh_from_usd(stage.GetPrimAtPath("/M"), Usd.TimeCode.Default())
    a, b, c = (mesh.points[mesh.triangles[:, k]] for k in range(3))
    assert np.all(np.cross(b - a, c - a)[:, 2] < 0)


@pytest.mark.parametrize("builder", [lambda: uv_sphere(1.5, 12, 6), lambda: bent_sheet(2, 3, 1, 4, 10)])
def test_write_usd_mesh_round_trips(builder):
    mesh = builder()
    stage = Usd.Stage.CreateInMemory()
    write_usd_mesh(stage, "/Model", mesh)
    back = mesh_from_usd(stage.GetPrimAtPath("/Model"), Usd.TimeCode.Default())
    assert len(back.points) == len(mesh.points) and len(back.triangles) == len(mesh.triangles)
    assert np.allclose(back.points[back.triangles], mesh.points[mesh.triangles], atol=1e-6)
    assert np.allclose(back.st[back.triangles], mesh.st[mesh.triangles], atol=1e-6)
    assert back.n_source_points == mesh.n_source_points
    assert (back.periodic_u, back.periodic_v) == (mesh.periodic_u, mesh.periodic_v)


def test_mesh_without_st_names_the_prim(testdata):
    stage = Usd.Stage.Open(str(testdata / "usd/TextureCoordinateTest/TextureCoordinateTest.usda"))
    back_plane = stage.GetPrimAtPath("/Asset/Scenes/Scene/BackPlane/BackPlaneMesh/submesh")
    with pytest.raises(MeshError, match="/Asset/Scenes/Scene/BackPlane/BackPlaneMesh/submesh.*primvars:st"):
        mesh_from_usd(back_plane, 0.0)
    quad = mesh_from_usd(stage.GetPrimAtPath("/Asset/Scenes/Scene/TopLeftObj/TopLeftMesh/submesh"), 0.0, st_primvar="st0")
    assert len(quad.points) == 4 and len(quad.triangles) == 2
    # glTF's st0 for this quad spans u in [0, 0.4], v in [0.6, 1] with u along +x, v along +y
    fit, *_ = np.linalg.lstsq(np.column_stack([quad.points[:, :2], np.ones(4)]), quad.st, rcond=None)
    assert fit[0, 0] > 0 and fit[1, 1] > 0 and abs(fit[1, 0]) < 1e-5 and abs(fit[0, 1]) < 1e-5


def test_bad_meshes_are_refused_with_a_reason():
    with pytest.raises(MeshError, match="vertex indices"):
        TriMesh(np.zeros((3, 3)), [[0, 1, 3]], np.zeros((3, 2)), [0], [0, 1, 2])
    with pytest.raises(MeshError, match="st must be"):
        TriMesh(np.zeros((3, 3)), [[0, 1, 2]], np.zeros((2, 2)), [0], [0, 1, 2])
    with pytest.raises(MeshError, match="non-finite"):
        TriMesh(np.full((3, 3), np.nan), [[0, 1, 2]], np.zeros((3, 2)), [0], [0, 1, 2])
    stage = Usd.Stage.CreateInMemory()
    geom = UsdGeom.Mesh.Define(stage, "/Bad")
    geom.CreatePointsAttr([Gf.Vec3f(0, 0, 0)] * 3)
    geom.CreateFaceVertexCountsAttr([3])
    geom.CreateFaceVertexIndicesAttr([0, 1, 2])
    UsdGeom.PrimvarsAPI(geom).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec2fArray([Gf.Vec2f(0, 0)] * 2)
    )
    with pytest.raises(MeshError, match="/Bad: primvars:st has 2 values, vertex interpolation needs 3"):
        mesh_from_usd(stage.GetPrimAtPath("/Bad"), 0.0)


def test_holes_are_dropped_and_a_faceless_mesh_is_refused():
    stage = Usd.Stage.CreateInMemory()
    geom = make_stage_mesh(stage, "/M")
    geom.CreateHoleIndicesAttr([0])
    mesh = mesh_from_usd(stage.GetPrimAtPath("/M"), 0.0)
    assert np.array_equal(mesh.face_index, [1, 1, 1])  # only the pentagon's fan is left
    geom.CreateHoleIndicesAttr([2])
    with pytest.raises(MeshError, match="/M: holeIndices reach outside the 2 faces"):
        mesh_from_usd(stage.GetPrimAtPath("/M"), 0.0)
    empty = UsdGeom.Mesh.Define(stage, "/Empty")
    empty.CreatePointsAttr([])
    empty.CreateFaceVertexCountsAttr([])
    empty.CreateFaceVertexIndicesAttr([])
    with pytest.raises(MeshError, match="/Empty: mesh has no faces"):
        mesh_from_usd(stage.GetPrimAtPath("/Empty"), 0.0)
