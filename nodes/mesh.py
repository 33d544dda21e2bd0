"""The model as a triangle mesh with one (u, v) per vertex, read from and written to USD.

The paper converts its B-spline models to polygon meshes before the warp (§3, step b) and
needs a global parameterization for texture mapping and for the uv-image (§4.1). A
:class:`TriMesh` is that polygon mesh in world space, triangulated, with ``st`` split at UV
seams so that every triangle interpolates (u, v) continuously: one output vertex per distinct
(USD point, st) pair. ``source_point`` leads back from the split vertices to the USD points,
so the warp (§5) can write warped points back as an over of the original mesh's ``points``.

The builders :func:`uv_sphere`, :func:`grid_patch` and :func:`bent_sheet` make the paper's
test shapes (the ball of Figure 11, the carpet of Figures 2 and 3) with known analytic
parameterizations, and :func:`write_usd_mesh` stores them as ``UsdGeom.Mesh`` prims.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class MeshError(ValueError):
    """A mesh that celtex cannot use: bad shapes, indices, values or a missing ``st``."""


@dataclass(frozen=True, eq=False)
class TriMesh:
    """A triangle mesh in world space with a per-vertex parameterization.

    Attributes
    ----------
    points : (V, 3) float64
        Vertex positions in world space.
    triangles : (T, 3) int64
        Vertex indices of each triangle, counter-clockwise seen from its front (USD's
        right-handed orientation).
    st : (V, 2) float64
        Parameter-space coordinates (u, v) = ``primvars:st`` of each vertex.
    face_index : (T,) int64
        The original polygon (USD face) each triangle came from.
    source_point : (V,) int64
        The original USD point index of each vertex; seam vertices share one.
    periodic_u, periodic_v : bool
        Whether the parameterization wraps in u or v (the uv-sphere's u does), so the
        silhouette stage ignores border edges there (§4.1, step 5).
    """

    points: np.ndarray
    triangles: np.ndarray
    st: np.ndarray
    face_index: np.ndarray
    source_point: np.ndarray
    periodic_u: bool = False
    periodic_v: bool = False

    def __post_init__(self) -> None:
        arrays = {
            "points": np.array(self.points, dtype=np.float64),
            "triangles": np.array(self.triangles, dtype=np.int64),
            "st": np.array(self.st, dtype=np.float64),
            "face_index": np.array(self.face_index, dtype=np.int64),
            "source_point": np.array(self.source_point, dtype=np.int64),
        }
        points, triangles, st = arrays["points"], arrays["triangles"], arrays["st"]
        if points.ndim != 2 or points.shape[1] != 3:
            raise MeshError(f"points must be (V, 3), got shape {points.shape}")
        n_vertices = len(points)
        if triangles.ndim != 2 or triangles.shape[1] != 3:
            raise MeshError(f"triangles must be (T, 3), got shape {triangles.shape}")
        if st.shape != (n_vertices, 2):
            raise MeshError(f"st must be (V, 2) = ({n_vertices}, 2), got shape {st.shape}")
        if arrays["face_index"].shape != (len(triangles),):
            raise MeshError(
                f"face_index must have one entry per triangle ({len(triangles)}), "
                f"got shape {arrays['face_index'].shape}"
            )
        if arrays["source_point"].shape != (n_vertices,):
            raise MeshError(
                f"source_point must have one entry per vertex ({n_vertices}), "
                f"got shape {arrays['source_point'].shape}"
            )
        if triangles.size and (triangles.min() < 0 or triangles.max() >= n_vertices):
            raise MeshError(
                f"triangle vertex indices must lie in [0, {n_vertices}), "
                f"got [{triangles.min()}, {triangles.max()}]"
            )
        if not np.all(np.isfinite(points)):
            raise MeshError(f"points hold {np.count_nonzero(~np.isfinite(points))} non-finite values")
        if not np.all(np.isfinite(st)):
            raise MeshError(f"st holds {np.count_nonzero(~np.isfinite(st))} non-finite values")
        if np.any(arrays["source_point"] < 0):
            raise MeshError("source_point indices must be non-negative")
        for name, array in arrays.items():
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def n_source_points(self) -> int:
        """The number of points of the original (unsplit) mesh."""
        return int(self.source_point.max()) + 1 if len(self.source_point) else 0

    def source_points(self) -> np.ndarray:
        """The original mesh's points (n_source_points, 3), gathered back from the split vertices.

        Seam copies of a point hold the same position, so any copy will do. A warp that
        moves points as a function of their position (§5) moves the copies alike, so
        ``dataclasses.replace(mesh, points=warped).source_points()`` is the over of the
        original ``points`` attribute (were copies to differ, one of them would win).
        """
        out = np.zeros((self.n_source_points, 3))
        out[self.source_point] = self.points
        return out


def _as_time_code(time):
    from pxr import Usd

    return time if isinstance(time, Usd.TimeCode) else Usd.TimeCode(time)


def mesh_from_usd(prim, time, *, st_primvar: str = "st") -> TriMesh:
    """Read a ``UsdGeom.Mesh`` at a time code as a world-space, seam-split :class:`TriMesh`.

    The prim's local-to-world transform at ``time`` is applied; polygons are triangulated by
    :func:`triangulate` (convex faces fanned, concave ones ear-clipped, self-crossing ones
    refused); holes (``holeIndices``) are dropped; a
    ``leftHanded`` orientation is flipped so triangles are always counter-clockwise from the
    front. ``st`` may be vertex, varying or faceVarying, indexed or not: each distinct
    (point, st) pair becomes one vertex, so a faceVarying seam yields two (§3b: the model
    needs a global parameterization; §4.1 renders it per vertex).

    Parameters
    ----------
    prim : Usd.Prim
        A ``UsdGeom.Mesh`` prim.
    time : float or Usd.TimeCode
        The time code to evaluate points, transform and st at.
    st_primvar : str
        The texture-coordinate primvar's name, without ``primvars:`` (glTF conversions
        use ``st0``).

    Raises
    ------
    MeshError
        If the prim is not a mesh, has no such primvar, or its topology or values are bad;
        the message names the prim path.
    """
    from pxr import UsdGeom

    path = prim.GetPath()
    if not prim.IsA(UsdGeom.Mesh):
        raise MeshError(f"{path}: not a UsdGeom.Mesh (type {prim.GetTypeName()!r})")
    tc = _as_time_code(time)
    geom = UsdGeom.Mesh(prim)
    points = geom.GetPointsAttr().Get(tc)
    counts = geom.GetFaceVertexCountsAttr().Get(tc)
    indices = geom.GetFaceVertexIndicesAttr().Get(tc)
    if points is None or counts is None or indices is None:
        raise MeshError(f"{path}: mesh lacks points, faceVertexCounts or faceVertexIndices at time {tc}")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    if counts.sum() != len(indices):
        raise MeshError(
            f"{path}: faceVertexCounts sum to {counts.sum()} but there are {len(indices)} faceVertexIndices"
        )
    if not len(counts):
        raise MeshError(f"{path}: mesh has no faces")
    if np.any(counts < 3):
        raise MeshError(f"{path}: {np.count_nonzero(counts < 3)} faces have fewer than 3 vertices")
    if indices.size and (indices.min() < 0 or indices.max() >= len(points)):
        raise MeshError(f"{path}: faceVertexIndices reach outside the {len(points)} points")

    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(st_primvar)
    if not primvar or not primvar.HasValue():
        raise MeshError(
            f"{path}: mesh has no primvars:{st_primvar} (texture coordinates); celtex needs a "
            "global (u, v) parameterization on every model"
        )
    st_values = primvar.ComputeFlattened(tc)
    if st_values is None:
        raise MeshError(f"{path}: primvars:{st_primvar} has no value at time {tc}")
    st_values = np.asarray(st_values, dtype=np.float64).reshape(-1, 2)
    interpolation = primvar.GetInterpolation()
    if interpolation in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        expected = len(points)
        corner_st_source = indices
    elif interpolation == UsdGeom.Tokens.faceVarying:
        expected = len(indices)
        corner_st_source = np.arange(len(indices))
    else:
        raise MeshError(
            f"{path}: primvars:{st_primvar} has {interpolation!r} interpolation; "
            "need vertex, varying or faceVarying"
        )
    if len(st_values) != expected:
        raise MeshError(
            f"{path}: primvars:{st_primvar} has {len(st_values)} values, "
            f"{interpolation} interpolation needs {expected}"
        )
    corner_st = st_values[corner_st_source]

    world = _local_to_world(geom, tc)
    points_world = points @ world[:3, :3].T + world[:3, 3]

    keep_face = np.ones(len(counts), dtype=bool)
    holes = geom.GetHoleIndicesAttr().Get(tc)
    if holes is not None and len(holes):
        holes = np.asarray(holes, dtype=np.int64)
        if holes.min() < 0 or holes.max() >= len(counts):
            raise MeshError(f"{path}: holeIndices reach outside the {len(counts)} faces")
        keep_face[holes] = False

    # One vertex per distinct (point, st) pair; np.unique sorts by point index first.
    keys = np.column_stack([indices.astype(np.float64), corner_st])
    unique_keys, corner_vertex = np.unique(keys, axis=0, return_inverse=True)
    corner_vertex = corner_vertex.reshape(-1)
    source_point = unique_keys[:, 0].astype(np.int64)

    try:
        corners, face_index = triangulate(points, counts, indices)
    except MeshError as error:
        raise MeshError(f"{path}: {error}") from None
    triangles = corner_vertex[corners]
    keep = keep_face[face_index]
    triangles, face_index = triangles[keep], face_index[keep]
    orientation = geom.GetOrientationAttr().Get(tc)
    if orientation == UsdGeom.Tokens.leftHanded:
        triangles = triangles[:, ::-1]
    if np.linalg.det(world[:3, :3]) < 0:  # a mirroring transform flips the winding too
        triangles = triangles[:, ::-1]
    try:
        return TriMesh(
            points=points_world[source_point],
            triangles=triangles,
            st=unique_keys[:, 1:],
            face_index=face_index,
            source_point=source_point,
            periodic_u=bool(prim.GetAttribute("celtex:periodicU").Get() or False),
            periodic_v=bool(prim.GetAttribute("celtex:periodicV").Get() or False),
        )
    except MeshError as error:
        raise MeshError(f"{path}: {error}") from None


def _local_to_world(geom, tc) -> np.ndarray:
    """The prim's local-to-world matrix at ``tc`` in the column-vector convention."""
    return np.array(geom.ComputeLocalToWorldTransform(tc), dtype=np.float64).T


def _fan(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan triangles of polygons as face-corner indices: (c0, ck, ck+1) for k = 1 .. n-2."""
    starts = np.cumsum(counts) - counts
    n_tris = counts - 2
    tri_face = np.repeat(np.arange(len(counts)), n_tris)
    first_tri = np.cumsum(n_tris) - n_tris
    k = np.arange(int(n_tris.sum())) - np.repeat(first_tri, n_tris) + 1
    base = starts[tri_face]
    return np.stack([base, base + k, base + k + 1], axis=1), tri_face


def _newell_normal(corners: np.ndarray) -> np.ndarray:
    """Newell's normal (F, 3) of polygons (F, n, 3): twice the vector area, along the winding."""
    return np.cross(corners, np.roll(corners, -1, axis=1)).sum(axis=1)


def _convex(corners: np.ndarray) -> np.ndarray:
    """Whether each polygon (F, n, 3) is convex: it turns one way at every corner (about its
    Newell normal; a zero-length edge or a straight corner turns neither way) and once round.
    A degenerate polygon (its corners on one line, or not finite) counts as convex: a fan of
    it draws nothing (and a non-finite point is refused when the mesh is made)."""
    normal = _newell_normal(corners)
    edge = np.roll(corners, -1, axis=1) - corners
    for _ in range(corners.shape[1] - 1):  # a zero-length edge goes on as the edge before it
        edge = np.where(np.all(edge == 0, axis=2, keepdims=True), np.roll(edge, 1, axis=1), edge)
    before = np.roll(edge, 1, axis=1)
    sine = np.einsum("fnk,fk->fn", np.cross(before, edge), normal)
    cosine = np.einsum("fnk,fnk->fn", before, edge) * np.linalg.norm(normal, axis=1)[:, None]
    scale = np.linalg.norm(before, axis=2) * np.linalg.norm(edge, axis=2) * np.linalg.norm(normal, axis=1)[:, None]
    fan_area = np.linalg.norm(np.cross(corners[:, 1:-1] - corners[:, :1], corners[:, 2:] - corners[:, :1]), axis=2)
    with np.errstate(invalid="ignore"):
        turns_one_way = np.all(sine >= -1e-9 * scale, axis=1)
        once_round = np.abs(np.arctan2(sine, cosine).sum(axis=1) - 2 * np.pi) < 1e-3
        degenerate = ~(fan_area.sum(axis=1) > 0) | ~np.all(np.isfinite(corners), axis=(1, 2))
    return degenerate | (turns_one_way & once_round)


def _segments_cross(a, b, c, d) -> bool:
    """Whether 2-D segments ab and cd share a point (touching or overlapping counts)."""
    def orient(p, q, r):
        return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    def on(p, q, r):  # r on segment pq, given collinear
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if o1 != o2 and o3 != o4:
        return True
    return ((o1 == 0 and on(a, b, c)) or (o2 == 0 and on(a, b, d))
            or (o3 == 0 and on(c, d, a)) or (o4 == 0 and on(c, d, b)))


def _ear_clip(polygon: np.ndarray) -> list[tuple[int, int, int]] | None:
    """Triangles (indices into ``polygon``) of a simple 2-D polygon (m, 2) wound
    counter-clockwise, by ear clipping; None where it is not simple (two edges that are not
    neighbours meet, or no ear is left)."""
    m = len(polygon)
    for i in range(m):
        for j in range(i + 2, m):
            if i == 0 and j == m - 1:
                continue  # neighbours across the closing edge
            if _segments_cross(polygon[i], polygon[(i + 1) % m], polygon[j], polygon[(j + 1) % m]):
                return None
    remaining = list(range(m))
    triangles = []
    while len(remaining) > 3:
        n = len(remaining)
        for k in range(n):
            a, b, c = remaining[k - 1], remaining[k], remaining[(k + 1) % n]
            pa, pb, pc = polygon[a], polygon[b], polygon[c]
            if (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pb[1] - pa[1]) * (pc[0] - pa[0]) <= 0:
                continue  # reflex or straight: no ear
            others = polygon[[r for r in remaining if r not in (a, b, c)]]
            d1 = (pb[0] - pa[0]) * (others[:, 1] - pa[1]) - (pb[1] - pa[1]) * (others[:, 0] - pa[0])
            d2 = (pc[0] - pb[0]) * (others[:, 1] - pb[1]) - (pc[1] - pb[1]) * (others[:, 0] - pb[0])
            d3 = (pa[0] - pc[0]) * (others[:, 1] - pc[1]) - (pa[1] - pc[1]) * (others[:, 0] - pc[0])
            if np.any((d1 >= 0) & (d2 >= 0) & (d3 >= 0)):
                continue  # another corner lies in it
            triangles.append((a, b, c))
            del remaining[k]
            break
        else:
            return None
    triangles.append(tuple(remaining))
    return triangles


def _not_simple(face: int, corners: int) -> MeshError:
    return MeshError(f"face {face} ({corners} corners) is not a simple polygon: its edges cross; "
                     "split it into simple faces")


def triangulate(points: np.ndarray, counts: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of a polygon mesh, as face-corner indices (into ``indices``), and their faces.

    A convex face is fanned from its first corner (exact, and what every renderer does); a
    concave one is ear-clipped in the plane of its Newell normal, each triangle wound as the
    face is. A face that is not a simple polygon (its edges cross, as a bow-tie's do) cannot
    be triangulated without changing its shape and is refused, naming it. Triangles keep the
    order of their faces.

    Raises
    ------
    MeshError
        For a face that is not a simple polygon (the message names the face index).
    """
    points = np.asarray(points, dtype=np.float64)
    counts = np.asarray(counts, dtype=np.int64)
    corners, face = _fan(counts)
    starts = np.cumsum(counts) - counts
    concave = []
    for n in np.unique(counts[counts > 3]):
        faces = np.nonzero(counts == n)[0]
        ring = starts[faces][:, None] + np.arange(n)
        concave.extend(faces[~_convex(points[indices[ring]])].tolist())
    if not concave:
        return corners, face
    clipped_corners, clipped_faces = [], []
    for f in concave:
        ring = starts[f] + np.arange(counts[f])
        polygon = points[indices[ring]]
        # drop repeated corners (a zero-length edge) before working in the face's plane
        distinct = np.ones(len(ring), bool)
        distinct[1:] = np.any(polygon[1:] != polygon[:-1], axis=1)
        distinct[0] = np.any(polygon[0] != polygon[distinct][-1]) if distinct[1:].any() else True
        ring, polygon = ring[distinct], polygon[distinct]
        normal = _newell_normal(polygon[None])[0]
        if not np.linalg.norm(normal) > 0:  # as much area wound each way: a symmetric bow-tie
            raise _not_simple(f, counts[f])
        axis_u = np.cross(normal, np.eye(3)[np.argmin(np.abs(normal))])
        axis_u /= np.linalg.norm(axis_u)
        axis_v = np.cross(normal / np.linalg.norm(normal), axis_u)
        ears = _ear_clip(np.stack([polygon @ axis_u, polygon @ axis_v], axis=1))
        if ears is None:
            raise _not_simple(f, counts[f])
        clipped_corners.append(ring[np.array(ears)])
        clipped_faces.append(np.full(len(ears), f))
    keep = ~np.isin(face, concave)
    corners = np.concatenate([corners[keep], *clipped_corners])
    face = np.concatenate([face[keep], *clipped_faces])
    order = np.argsort(face, kind="stable")
    return corners[order], face[order]


def write_usd_mesh(stage, path: str, mesh: TriMesh):
    """Define a ``UsdGeom.Mesh`` at ``path`` holding ``mesh`` (in the prim's local space).

    The original points are written (gathered through ``source_point``), with one triangle
    per face, and ``primvars:st`` as vertex interpolation where every point has one st, or
    faceVarying (indexed) where seams split points, so :func:`mesh_from_usd` reads back the
    same split. Periodicity is recorded in the custom attributes ``celtex:periodicU`` and
    ``celtex:periodicV``.

    Returns
    -------
    UsdGeom.Mesh
    """
    from pxr import Sdf, UsdGeom, Vt

    geom = UsdGeom.Mesh.Define(stage, path)
    source = mesh.source_point
    geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(mesh.source_points().astype(np.float32)))
    geom.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(mesh.triangles), 3, dtype=np.int32)))
    geom.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(source[mesh.triangles].reshape(-1).astype(np.int32)))
    geom.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    geom.CreateDoubleSidedAttr(True)
    low, high = mesh.points.min(axis=0), mesh.points.max(axis=0)
    geom.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([low, high]).astype(np.float32)))
    seams = len(np.unique(source)) != len(source)
    primvars = UsdGeom.PrimvarsAPI(geom)
    if seams:
        st = primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(mesh.st.astype(np.float32)))
        st.SetIndices(Vt.IntArray.FromNumpy(mesh.triangles.reshape(-1).astype(np.int32)))
    else:
        st = primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        by_point = np.zeros((mesh.n_source_points, 2), dtype=np.float32)
        by_point[source] = mesh.st
        st.Set(Vt.Vec2fArray.FromNumpy(by_point))
    prim = geom.GetPrim()
    for name, value in (("celtex:periodicU", mesh.periodic_u), ("celtex:periodicV", mesh.periodic_v)):
        if value:
            prim.CreateAttribute(name, Sdf.ValueTypeNames.Bool, custom=True, variability=Sdf.VariabilityUniform).Set(True)
    return geom


def _grid_triangles(n_u: int, n_v: int) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of a (n_u + 1) x (n_v + 1) vertex grid indexed ``j * (n_u + 1) + i``.

    Each cell (i, j) gives two counter-clockwise triangles (seen with u right, v up) that
    share face index ``j * n_u + i``.
    """
    i, j = np.meshgrid(np.arange(n_u), np.arange(n_v))
    i, j = i.reshape(-1), j.reshape(-1)
    row = n_u + 1
    a, b = j * row + i, j * row + i + 1
    c, d = (j + 1) * row + i + 1, (j + 1) * row + i
    triangles = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    cell = j * n_u + i
    order = np.argsort(np.concatenate([cell, cell]), kind="stable")
    return triangles[order], np.concatenate([cell, cell])[order]


def _grid_st(n_u: int, n_v: int) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0.0, 1.0, n_u + 1), np.linspace(0.0, 1.0, n_v + 1))
    return np.column_stack([u.reshape(-1), v.reshape(-1)])


def _check_resolution(n_u: int, n_v: int, *, min_u: int = 1, min_v: int = 1) -> None:
    if int(n_u) != n_u or int(n_v) != n_v or n_u < min_u or n_v < min_v:
        raise MeshError(f"need integer n_u >= {min_u} and n_v >= {min_v}, got n_u={n_u}, n_v={n_v}")


def grid_patch(width: float, height: float, n_u: int, n_v: int) -> TriMesh:
    """A planar ``width`` x ``height`` rectangle in the z = 0 plane, centred on the origin.

    u runs along +x and v along +y, st = (u, v) with (0, 0) at (-width/2, -height/2); the
    front faces +z. Each of the n_u x n_v cells is one face (two triangles).
    """
    _check_resolution(n_u, n_v)
    st = _grid_st(n_u, n_v)
    points = np.column_stack([(st[:, 0] - 0.5) * width, (st[:, 1] - 0.5) * height, np.zeros(len(st))])
    triangles, face = _grid_triangles(n_u, n_v)
    return TriMesh(points, triangles, st, face, np.arange(len(st)))


def uv_sphere(radius: float, n_u: int, n_v: int) -> TriMesh:
    """A sphere about the origin with poles on the y axis: the paper's ball (§7, Figure 11).

    The analytic parameterization, exact at the vertices, is

        x = r sin(pi v) sin(2 pi u),  y = -r cos(pi v),  z = r sin(pi v) cos(2 pi u),

    so v runs from the south pole (v = 0) to the north pole (v = 1) and u turns
    counter-clockwise about +y starting on +z. u is periodic: the seam column u = 1 repeats
    the points of u = 0 with their own st, and each pole is one point split into n_u
    vertices at u = (i + 0.5) / n_u, so st is continuous on every triangle.
    """
    _check_resolution(n_u, n_v, min_u=3, min_v=2)
    row = n_u + 1
    u_ring, v_ring = np.meshgrid(np.arange(row) / n_u, np.arange(1, n_v) / n_v)
    u_pole = (np.arange(n_u) + 0.5) / n_u
    st = np.concatenate([
        np.column_stack([u_pole, np.zeros(n_u)]),
        np.column_stack([u_ring.reshape(-1), v_ring.reshape(-1)]),
        np.column_stack([u_pole, np.ones(n_u)]),
    ])
    theta, phi = 2.0 * np.pi * st[:, 0], np.pi * st[:, 1]
    ring = np.sin(phi)
    points = radius * np.column_stack([ring * np.sin(theta), -np.cos(phi), ring * np.cos(theta)])
    points[:n_u] = (0.0, -radius, 0.0)
    points[-n_u:] = (0.0, radius, 0.0)

    # Source points: south pole 0, ring points (seam column shares i = 0), north pole last.
    ring_i, ring_j = np.meshgrid(np.arange(row), np.arange(n_v - 1))
    ring_source = 1 + ring_j.reshape(-1) * n_u + ring_i.reshape(-1) % n_u
    north = 1 + (n_v - 1) * n_u
    source = np.concatenate([np.zeros(n_u, np.int64), ring_source, np.full(n_u, north)])

    i = np.arange(n_u)
    first_ring = n_u
    south = np.stack([i, first_ring + i + 1, first_ring + i], axis=1)  # counter-clockwise from outside
    cells, cell_face = _grid_triangles(n_u, n_v - 2)
    last_ring = first_ring + (n_v - 2) * row
    north_tris = np.stack([last_ring + i, last_ring + i + 1, first_ring + (n_v - 1) * row + i], axis=1)
    triangles = np.concatenate([south, cells + first_ring, north_tris])
    face = np.concatenate([i, cell_face + n_u, i + n_u + n_u * (n_v - 2)])
    return TriMesh(points, triangles, st, face, source, periodic_u=True)


def bent_sheet(
    width: float, depth: float, height: float, n_u: int, n_v: int, *,
    curl_fraction: float = 0.5, curl_turns: float = 1.125, end_radius: float = 0.5,
) -> TriMesh:
    """A carpet patch like the paper's Figure 3: a flat floor rising at the back into a curl.

    The patch is ``width`` wide along x (u, centred) and its v runs from the front edge
    (v = 0, at z = +depth/2 on the floor y = 0) back along -z. The last ``curl_fraction``
    of v rolls up, over and forward into a spiral of ``curl_turns`` turns about a fixed
    axis at height ``height`` / 2 whose radius shrinks linearly from ``height`` / 2 to
    ``end_radius`` times that, so the roll never meets itself. Seen from a camera in front
    at about the roll's height it shows the four borders (u = 0, u = 1, v = 0, v = 1) and
    an upper (top of the roll) and a lower (bottom of the inner turn) silhouette, the
    features §3 and §4.1 list for the carpet. The front side (top of the floor) faces +y.
    """
    _check_resolution(n_u, n_v, min_v=2)
    if not 0.0 < curl_fraction < 1.0:
        raise MeshError(f"curl_fraction must lie in (0, 1), got {curl_fraction}")
    if curl_turns <= 0.0 or not 0.0 < end_radius <= 1.0:
        raise MeshError(f"need curl_turns > 0 and end_radius in (0, 1], got {curl_turns}, {end_radius}")
    st = _grid_st(n_u, n_v)
    u, v = st[:, 0], st[:, 1]
    flat_end = 1.0 - curl_fraction
    floor_length = depth * flat_end
    back_z = depth / 2.0 - floor_length
    axis_height = height / 2.0
    along_curl = np.clip((v - flat_end) / curl_fraction, 0.0, 1.0)
    angle = along_curl * 2.0 * np.pi * curl_turns
    radius = axis_height * (1.0 - (1.0 - end_radius) * along_curl)
    on_floor = v <= flat_end
    z = np.where(on_floor, depth / 2.0 - v / flat_end * floor_length, back_z - radius * np.sin(angle))
    y = np.where(on_floor, 0.0, axis_height - radius * np.cos(angle))
    points = np.column_stack([(u - 0.5) * width, y, z])
    # u along +x and v along -z: counter-clockwise in (u, v) already faces up (+y).
    triangles, face = _grid_triangles(n_u, n_v)
    return TriMesh(points, triangles, st, face, np.arange(len(st)))


#: Points closer than this fraction of the mesh's size are one point for topology: a few
#: float32 steps (2**-23 = 1.2e-7) at the mesh's scale, so a pole or seam written as
#: repeated points welds even where a tool computed them in single precision.
WELD_TOLERANCE = 1e-6


def weld_points(points: np.ndarray, *, tolerance: float = WELD_TOLERANCE) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident points: ``(welded, index)`` with ``points[i]`` welded into ``welded[index[i]]``.

    Points within ``tolerance`` times the mesh's bounding-box diagonal of each other (linked
    transitively) become one, keeping the first of them. A uv seam split for st, a pole
    stored as a ring of repeated points, a sheet closed by repeating its first column: all are
    one surface in the welded topology (paper §4.1's borders are edges of *one* polygon).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    if n == 0:
        return points, np.zeros(0, dtype=np.int64)
    reach = tolerance * max(float(np.linalg.norm(np.ptp(points, axis=0))), 1e-300)
    pairs = cKDTree(points).query_pairs(reach, output_type="ndarray")
    _, label = connected_components(coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)),
                                    directed=False)
    first = np.full(label.max() + 1, n)
    np.minimum.at(first, label, np.arange(n))
    return points[first], label.astype(np.int64)


#: Parameter-space extremum of each border kind: (axis of st, value).
BORDER_EXTREMA = {"border:u0": (0, 0.0), "border:u1": (0, 1.0), "border:v0": (1, 0.0), "border:v1": (1, 1.0)}


def border_labels(mesh: TriMesh, *, tolerance: float = 1e-3) -> tuple[str, ...]:
    """The kinds of border the mesh really has (paper §4.1: "a border edge is an edge adjacent
    to just one polygon of the mesh").

    Edges are taken in the welded topology (:func:`weld_points`): uv seams, a sphere's poles
    (one point split per triangle, or stored as a ring of repeated points) and a sheet closed
    by repeating its first column are interior, not borders; triangles that welding collapses
    are left out. A border edge whose two ends lie at u = 0 (u = 1, v = 0, v = 1) within
    ``tolerance`` makes ``border:u0`` (…) a kind this mesh has; the silhouette stage labels
    nothing else a border.
    """
    _, point = weld_points(mesh.points)
    tris = point[mesh.triangles]
    whole = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 2] != tris[:, 0])
    tris, corners = tris[whole], mesh.triangles[whole]
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    ends = np.concatenate([corners[:, [0, 1]], corners[:, [1, 2]], corners[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    border = counts[inverse.ravel()] == 1
    st = mesh.st[ends[border]]  # (B, 2 ends, 2)
    found = []
    for label, (axis, value) in BORDER_EXTREMA.items():
        if np.any(np.all(np.abs(st[:, :, axis] - value) <= tolerance, axis=1)):
            found.append(label)
    return tuple(found)
