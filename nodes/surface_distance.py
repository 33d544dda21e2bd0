"""Distances along the surface of the undeformed reference mesh (paper §5.1's "distance along
the surface of the model", one of the two d(t) of eq. 3).

Shortest paths with :func:`scipy.sparse.csgraph.dijkstra`, from all sources in one call per
block, on a graph of the mesh's edges plus every chord shorter than a few mesh edges
(:func:`chord_graph`). Paths along mesh edges alone zig-zag and overestimate geodesics by
7 % on average on a uv-sphere whatever its resolution; the short chords let paths run in
almost any direction: 0.4 % mean and 2.5 % worst error at a radius of three edges (1.7 % and
8 % at two), for about five times the edges-only time (tests/test_warp.py and
bench/bench_warp.py measure it against great-circle distances). Each source (a marker
sample's surface point, anywhere on a face) is its own graph node sending chords to the
vertices within the same radius, so distances near it are exact and the sources' mutual
distances come from the same run.

Coincident vertices (a uv seam split for st, a pole) are welded first
(:func:`celtex.nodes.mesh.weld_points`), so the graph is not cut along the seam.

The heat method (Crane et al. 2013) was weighed and not built: it needs a cotangent
Laplacian with boundary conditions for open sheets (the carpet), a time step tuned to the
mesh and two sparse solves per source, and it smooths the distance most near the source,
where eq. (3)'s contribution is most sensitive; the chord graph is exact there, its error
(measured above) is already small beside what a fall-off weight needs, and its cost is
plain and predictable (dijkstra, one call per block of sources).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from celtex.nodes.mesh import weld_points

#: Sources per dijkstra call: bounds the float64 block scipy returns (sources x nodes).
SOURCE_BLOCK = 64


class SurfaceDistances(NamedTuple):
    """Surface distances from K source points on a mesh, in world units.

    to_vertices : (K, V) float32
        From each source to each mesh vertex.
    between_sources : (K, J) float64
        From each source to each target point (by default the sources themselves).
    """

    to_vertices: np.ndarray
    between_sources: np.ndarray


def _check_mesh(points, triangles) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=np.float64)
    triangles = np.asarray(triangles)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"points must have shape (V, 3) with V > 0, got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("points contain NaN or infinite values")
    if triangles.ndim != 2 or triangles.shape[1] != 3 or len(triangles) == 0:
        raise ValueError(f"triangles must have shape (T, 3) with T > 0, got {triangles.shape}")
    if not np.issubdtype(triangles.dtype, np.integer):
        raise ValueError(f"triangles must hold integer vertex indices, got {triangles.dtype}")
    if triangles.min() < 0 or triangles.max() >= len(points):
        raise ValueError(f"triangles index vertices outside 0..{len(points) - 1}")
    return points, triangles.astype(np.int64)


def chord_graph(points: np.ndarray, triangles: np.ndarray, *, radius: float) -> csr_matrix:
    """The symmetric (V, V) graph of mesh edges and of all chords shorter than ``radius``.

    Every edge is weighted by its Euclidean length. On a smooth surface a short chord is the
    geodesic to within (length^3 curvature^2 / 24), so paths through this graph bend in many
    directions instead of zig-zagging along mesh edges; the mesh edges keep long, thin
    triangles connected.

    Parameters
    ----------
    points : (V, 3)
    triangles : (T, 3) int
    radius : float
        Chords up to this length join any two vertices. It must stay below the thickness of
        thin parts and gaps of the model (a folded sheet), or paths jump across them.
    """
    points, triangles = _check_mesh(points, triangles)
    n = len(points)
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]],
                            cKDTree(points).query_pairs(radius, output_type="ndarray").reshape(-1, 2)])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    edges = edges[edges[:, 0] != edges[:, 1]]
    length = np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1)
    return coo_matrix((np.concatenate([length, length]), (np.concatenate([edges[:, 0], edges[:, 1]]),
                                                         np.concatenate([edges[:, 1], edges[:, 0]]))),
                      shape=(n, n)).tocsr()


def surface_distances(points, triangles, sources, *, targets=None, radius: float = 3.0) -> SurfaceDistances:
    """Distances along the mesh surface from each source point to every vertex and target.

    Parameters
    ----------
    points : (V, 3)
        The reference mesh's vertices (world space).
    triangles : (T, 3) int
    sources : (K, 3)
        Points on (or very near) the surface: the marker samples' 3-D points.
    targets : (J, 3), optional
        Further surface points to measure to (default: the sources themselves).
    radius : float
        Chord radius of :func:`chord_graph`, in median mesh-edge lengths (sources and
        targets are joined by chords to every vertex within it, or else to their nearest
        vertex). 3 gives 0.4 % mean error on a uv-sphere; 1 (mesh edges only) gives 7 %.

    Returns
    -------
    SurfaceDistances
        ``to_vertices`` (K, V) float32 in the original vertex order, ``between_sources``
        (K, J) float64 from sources to targets. Parts of the mesh that no path reaches are
        ``inf``.
    """
    points, triangles = _check_mesh(points, triangles)
    sources = _check_points("sources", sources)
    targets = sources if targets is None else _check_points("targets", targets)
    if not radius > 0:
        raise ValueError(f"radius must be positive, got {radius}")
    welded, vertex_of = weld_points(points)
    faces = vertex_of[triangles]
    faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])]
    if len(faces) == 0:
        raise ValueError("the mesh has no triangle of non-zero size")
    reach = radius * median_edge_length(welded, faces)
    tree = cKDTree(welded)
    graph = chord_graph(welded, faces, radius=reach).tocoo()
    n, k = len(welded), len(sources)
    source_of, source_vertex, source_link, _ = _links(tree, welded, sources, reach)
    # sources only send (directed links), so no path passes through another source
    full = csr_matrix((np.concatenate([graph.data, source_link]),
                       (np.concatenate([graph.row, n + source_of]), np.concatenate([graph.col, source_vertex]))),
                      shape=(n + k, n + k))
    _, target_vertex, target_link, segment = _links(tree, welded, targets, reach)
    chord = np.linalg.norm(sources[:, None] - targets[None], axis=2)
    to_vertices = np.empty((k, len(points)), dtype=np.float32)
    between = np.empty((k, len(targets)))
    for start in range(0, k, SOURCE_BLOCK):
        block = dijkstra(full, directed=True, indices=n + np.arange(start, min(start + SOURCE_BLOCK, k)))[:, :n]
        to_vertices[start:start + len(block)] = block[:, vertex_of]
        # into target b: the best of its links, d(a, v) + |v - b|
        between[start:start + len(block)] = np.minimum.reduceat(block[:, target_vertex] + target_link, segment, axis=1)
    between = np.where(chord < reach, np.minimum(between, chord), between)
    return SurfaceDistances(to_vertices=to_vertices, between_sources=between)


def median_edge_length(points, triangles) -> float:
    """The median length of the triangles' edges, zero-length ones (poles) left out."""
    points, triangles = _check_mesh(points, triangles)
    lengths = np.linalg.norm(points[triangles] - points[np.roll(triangles, 1, axis=1)], axis=2).ravel()
    lengths = lengths[lengths > 0]
    if len(lengths) == 0:
        raise ValueError("the mesh has no edge of non-zero length")
    return float(np.median(lengths))


def _check_points(what: str, points) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0 or not np.all(np.isfinite(points)):
        raise ValueError(f"{what} must be finite with shape (K, 3), K > 0, got shape {points.shape}")
    return points


def _links(tree: cKDTree, welded: np.ndarray, points: np.ndarray, reach: float):
    """Chords from each point to the vertices within ``reach`` (or its nearest vertex):
    (point index, vertex, length, start of each point's run) per chord."""
    links = [near if len(near) else [nearest] for near, nearest in
             zip(tree.query_ball_point(points, reach), tree.query(points)[1])]
    point_of = np.concatenate([np.full(len(near), i) for i, near in enumerate(links)])
    vertex = np.concatenate(links).astype(np.int64)
    # a zero-length link would be dropped as "no edge": keep it, vanishingly short
    length = np.maximum(np.linalg.norm(points[point_of] - welded[vertex], axis=1), 1e-12 * reach)
    start = np.concatenate([[0], np.cumsum([len(near) for near in links])[:-1]])
    return point_of, vertex, length, start
