"""Snapping an artist's rough stroke onto the ink: drawing markers (paper §4.4).

The paper lets the cursor "snap onto nearby artwork" with contour tracing after Gleicher and
Mortensen and Barrett's intelligent scissors [8, 16]. Here the artwork is the scan's ink matte
(:func:`celtex.nodes.scan.ink_matte`), so the "edge" to follow is the centreline of a line of
ink, not an intensity edge:

1. :func:`scissors_cost` makes a cost image that is low along ink centrelines;
2. each point of the rough stroke is snapped to the cheapest ink pixel near it (the "cursor
   snap" of intelligent scissors);
3. successive snapped points are joined by the minimum-cost 8-connected path
   (``scipy.sparse.csgraph.dijkstra``) over a graph restricted to a band around the drawn
   segment, so the work per segment stays bounded and the path cannot wander to other lines.

The result is a pixel chain at pixel centres, ordered from the stroke's start to its end, that
the fit (§4.2) approximates with a B-spline. Where no ink is near, the stroke is kept as drawn
and the segment is reported, so the log can tell the artist.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.imageio import ImageReadError, read_image
from celtex.nodes.kinds import INK, TRACES
from celtex.nodes.markers_layer import new_trace_layer, read_strokes, write_trace
from celtex.nodes.node_io import save_layer

__all__ = ["TraceNode", "TraceResult", "scissors_cost", "trace_stroke"]

# The four "forward" neighbours of an 8-connected grid, (drow, dcol); the other four are
# the same edges seen from the far end (the graph is undirected).
_FORWARD = np.array([[0, 1], [1, -1], [1, 0], [1, 1]])

# Cost per px of distance when snapping a stroke point: the centre of the nearest line wins
# over a slightly cheaper line a few pixels farther away. A thick line's centre costs about
# 0.6 less than a 2 px line's, so at 0.1 per px a point on a thin fin edge snapped onto a
# thick outline 5 px away, and the trace hooked along it.
_SNAP_DISTANCE_COST = 0.3


@dataclass(frozen=True)
class TraceResult:
    """A traced stroke.

    Attributes
    ----------
    chain
        float64 ``(N, 2)`` image-space points ``(x, y)`` at pixel centres, 8-connected
        (successive points differ by at most one pixel in x and in y), from the stroke's
        start to its end.
    snapped
        bool ``(N,)``: whether each chain point came from a segment snapped onto ink.
    unsnapped_segments
        Indices ``i`` of the stroke's segments (from stroke point ``i`` to ``i + 1``) that
        found no ink within the band and were kept as drawn.
    """

    chain: np.ndarray
    snapped: np.ndarray
    unsnapped_segments: tuple[int, ...]

    @property
    def fully_snapped(self) -> bool:
        return not self.unsnapped_segments


def scissors_cost(coverage: np.ndarray, *, blur_sigma: float = 1.0, centre_weight: float = 1.0) -> np.ndarray:
    """Per-pixel cost of a path through each pixel: low on ink centrelines, ~1 + w off ink.

    ``cost = 1 − (G_σ * a) + w / (1 + d)``, with ``a`` the ink coverage, ``G_σ`` a Gaussian
    blur (which makes the middle of a thin anti-aliased line the darkest point of its
    cross-section) and ``d`` the distance (px) from an ink pixel (``a ≥ 0.5``) to the nearest
    non-ink pixel, 0 off ink (which pulls the path to the middle of thick lines, where the
    blur alone is flat).

    Parameters
    ----------
    coverage
        ``(H, W)`` ink coverage in [0, 1]: the A of the scan's ink matte.
    blur_sigma
        Gaussian sigma in px; about the half-width of the thinnest lines.
    centre_weight
        ``w``, the weight of the distance-to-centre term.
    """
    coverage = np.asarray(coverage, dtype=np.float64)
    if coverage.ndim != 2:
        raise ValueError(f"coverage must be (height, width), got shape {coverage.shape}")
    if not np.isfinite(coverage).all():
        raise ValueError("coverage holds NaN or infinite values")
    blurred = ndimage.gaussian_filter(np.clip(coverage, 0.0, 1.0), blur_sigma) if blur_sigma > 0 else coverage
    depth = ndimage.distance_transform_edt(coverage >= 0.5)
    return 1.0 - np.clip(blurred, 0.0, 1.0) + centre_weight / (1.0 + depth)


def _segment_band(shape: tuple[int, int], p0: np.ndarray, p1: np.ndarray, radius: float) -> tuple[slice, slice, np.ndarray]:
    """The pixels whose centres lie within ``radius`` of segment p0-p1: a window and mask."""
    lo = np.floor(np.minimum(p0, p1) - radius).astype(int)
    hi = np.ceil(np.maximum(p0, p1) + radius).astype(int) + 1
    col0, row0 = max(lo[0], 0), max(lo[1], 0)
    col1, row1 = min(hi[0], shape[1]), min(hi[1], shape[0])
    rows, cols = np.mgrid[row0:row1, col0:col1]
    centres = np.stack([cols + 0.5, rows + 0.5], axis=-1)
    d = p1 - p0
    length2 = float(d @ d)
    t = np.clip(((centres - p0) @ d) / length2, 0.0, 1.0) if length2 > 0 else np.zeros(rows.shape)
    distance = np.linalg.norm(centres - (p0 + t[..., None] * d), axis=-1)
    return slice(row0, row1), slice(col0, col1), distance <= radius


def _band_path(cost: np.ndarray, band: np.ndarray, start: tuple[int, int], end: tuple[int, int]) -> np.ndarray | None:
    """Minimum-cost 8-connected path (rows, cols) from ``start`` to ``end`` within ``band``."""
    h, w = band.shape
    index = np.full(band.shape, -1, dtype=np.int64)
    index[band] = np.arange(int(band.sum()))
    rows, cols = np.nonzero(band)
    sources, targets, weights = [], [], []
    for drow, dcol in _FORWARD:
        r2, c2 = rows + drow, cols + dcol
        inside = (r2 >= 0) & (r2 < h) & (c2 >= 0) & (c2 < w)
        r1, c1, r2, c2 = rows[inside], cols[inside], r2[inside], c2[inside]
        linked = band[r2, c2]
        r1, c1, r2, c2 = r1[linked], c1[linked], r2[linked], c2[linked]
        step = np.hypot(drow, dcol)
        sources.append(index[r1, c1])
        targets.append(index[r2, c2])
        weights.append(step * 0.5 * (cost[r1, c1] + cost[r2, c2]))
    n = int(band.sum())
    graph = sparse.csr_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))), shape=(n, n),
    )
    source, target = index[start], index[end]
    _, predecessors = csgraph.dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    if source != target and predecessors[target] < 0:
        return None
    # Walk back along the path: a loop over the path's own pixels, not the image's.
    path = [target]
    while path[-1] != source:
        path.append(predecessors[path[-1]])
    path = np.array(path[::-1])
    return np.stack([rows[path], cols[path]], axis=1)


def _drawn_pixels(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """The segment p0-p1 as an 8-connected run of pixels (rows, cols), as drawn."""
    a = np.floor(p0[::-1]).astype(int)
    b = np.floor(p1[::-1]).astype(int)
    steps = int(np.abs(b - a).max())
    t = np.linspace(0.0, 1.0, steps + 1)[:, None]
    return np.rint(a + t * (b - a)).astype(int)


def trace_stroke(
    coverage: np.ndarray,
    stroke: np.ndarray,
    *,
    band_radius: float = 8.0,
    snap_radius: float = 7.0,
    ink_threshold: float = 0.5,
    max_gap_fraction: float = 0.25,
    blur_sigma: float = 1.0,
    centre_weight: float = 1.0,
    cost: np.ndarray | None = None,
) -> TraceResult:
    """Snap a rough stroke onto the ink and trace it as a pixel chain (§4.4).

    Parameters
    ----------
    coverage
        ``(H, W)`` ink coverage in [0, 1] (the A channel of the scan's ink matte).
    stroke
        ``(M, 2)`` image-space points ``(x, y)`` of the artist's stroke, ``M >= 2``, in order.
    band_radius
        Paths between successive stroke points stay within this distance (px) of the drawn
        segment between them.
    snap_radius
        A stroke point snaps to the ink pixel (coverage ≥ ``ink_threshold``) within this
        distance (px) that minimises :func:`scissors_cost` + 0.1 per px of distance: the
        centreline of the nearest line.
    ink_threshold
        Coverage at which a pixel counts as ink.
    max_gap_fraction
        A snapped path may run off the ink for at most this fraction of its pixels (a gap in
        the line); beyond it the segment is kept as drawn.
    blur_sigma, centre_weight
        Passed to :func:`scissors_cost`.
    cost
        A cost image already made by :func:`scissors_cost` from this ``coverage``, to share
        between the strokes of one drawing; ``blur_sigma`` and ``centre_weight`` are then
        unused.

    Returns
    -------
    TraceResult
        The chain, per-point snapped flags, and the segments kept as drawn.
    """
    coverage = np.asarray(coverage, dtype=np.float64)
    stroke = np.asarray(stroke, dtype=np.float64)
    if coverage.ndim != 2:
        raise ValueError(f"coverage must be (height, width), got shape {coverage.shape}")
    if stroke.ndim != 2 or stroke.shape[1] != 2 or len(stroke) < 2:
        raise ValueError(f"a stroke must be (M, 2) points with M >= 2, got shape {stroke.shape}")
    if not np.isfinite(stroke).all():
        raise ValueError("the stroke holds NaN or infinite coordinates")
    h, w = coverage.shape
    outside = np.nonzero((stroke[:, 0] < 0) | (stroke[:, 0] >= w) | (stroke[:, 1] < 0) | (stroke[:, 1] >= h))[0]
    if len(outside):
        raise ValueError(
            f"stroke points {outside.tolist()} lie outside the {w}x{h} image, e.g. {stroke[outside[0]].tolist()}"
        )
    if not 0 < snap_radius <= band_radius:
        raise ValueError(f"need 0 < snap_radius <= band_radius, got {snap_radius} and {band_radius}")
    if cost is None:
        cost = scissors_cost(coverage, blur_sigma=blur_sigma, centre_weight=centre_weight)
    elif np.shape(cost) != coverage.shape:
        raise ValueError(f"cost must have the coverage's shape {coverage.shape}, got {np.shape(cost)}")
    ink = coverage >= ink_threshold
    anchors = [_snap(point, cost, ink, snap_radius) for point in stroke]

    pieces, flags, unsnapped = [], [], []
    for i in range(len(stroke) - 1):
        a, b = anchors[i], anchors[i + 1]
        path = None
        if a is not None and b is not None:
            rows, cols, band = _segment_band(coverage.shape, stroke[i], stroke[i + 1], band_radius)
            local = _band_path(cost[rows, cols], band, (a[0] - rows.start, a[1] - cols.start),
                               (b[0] - rows.start, b[1] - cols.start))
            if local is not None:
                path = local + [rows.start, cols.start]
                if np.mean(~ink[path[:, 0], path[:, 1]]) > max_gap_fraction:
                    path = None
        if path is None:
            unsnapped.append(i)
            start = np.array([a[1] + 0.5, a[0] + 0.5]) if a is not None else stroke[i]
            end = np.array([b[1] + 0.5, b[0] + 0.5]) if b is not None else stroke[i + 1]
            path = _drawn_pixels(start, end)
        if pieces:
            path = path[1:]  # the joint is the previous piece's last pixel
        pieces.append(path)
        flags.append(np.full(len(path), i not in unsnapped))
    pixels = np.concatenate(pieces)
    return TraceResult(
        chain=pixels[:, ::-1].astype(np.float64) + 0.5,
        snapped=np.concatenate(flags),
        unsnapped_segments=tuple(unsnapped),
    )


def _snap(point: np.ndarray, cost: np.ndarray, ink: np.ndarray, radius: float) -> tuple[int, int] | None:
    """The (row, col) of the best ink pixel within ``radius`` of ``point``, or None."""
    rows, cols, near = _segment_band(cost.shape, point, point, radius)
    candidates = near & ink[rows, cols]
    if not candidates.any():
        return None
    r, c = np.nonzero(candidates)
    r, c = r + rows.start, c + cols.start
    distance = np.hypot(c + 0.5 - point[0], r + 0.5 - point[1])
    best = np.argmin(cost[r, c] + _SNAP_DISTANCE_COST * distance)
    return int(r[best]), int(c[best])


class TraceNode(NodeType):
    """Step (d): the artist's rough strokes snapped onto the ink (§4.4)."""

    name = "trace"
    version = 2  # 2: stroke points snap at 0.3 cost per px of distance, not 0.1
    doc = "Snap the artist's rough strokes to the ink with intelligent scissors, giving pixel chains (§4.4)."
    inputs = (Input("ink", INK, "the drawing's ink matte from scan"),)
    params = (
        Param("strokes", "prim", None, "scope of the strokes: linear BasisCurves in image pixels, time-sampled"),
        Param("band_radius", "float", 8.0, "a traced path stays this close (px) to the drawn stroke", range=(1.0, None)),
        Param("snap_radius", "float", 7.0, "a stroke point snaps to ink this close (px)", range=(0.0, None)),
    )
    outputs = (Output("traces", TRACES, "one linear BasisCurves per stroke under /Traces (schemas/files/markers.md)"),)

    def compute(self, ctx) -> None:
        (ink_path,) = ctx.inputs["ink"]
        try:
            coverage = read_image(ink_path).channel("A")
        except ImageReadError as exc:
            raise BadInput(exc.message, file=str(ink_path)) from None
        cost = scissors_cost(coverage)
        stage = new_trace_layer(ctx.output("traces"))
        for name, (xy, closed) in read_strokes(ctx.stage(), ctx.params["strokes"], ctx.frame).items():
            distinct = len(np.unique(xy, axis=0))
            if distinct < 2:  # checked before closing: a closed one-point stroke is no curve either
                raise BadInput(f"stroke {ctx.params['strokes']}/{name} has {distinct} distinct point(s); "
                               "a stroke needs two")
            stroke = np.concatenate([xy, xy[:1]]) if closed else xy
            result = trace_stroke(coverage, stroke, band_radius=ctx.params["band_radius"],
                                  snap_radius=ctx.params["snap_radius"], cost=cost)
            chain = result.chain[:-1] if closed and len(result.chain) > 2 else result.chain
            if result.unsnapped_segments:
                first = result.unsnapped_segments[0]
                ctx.warn(f"stroke segments {list(result.unsnapped_segments)} found no ink; kept as drawn",
                         where=tuple((stroke[first] + stroke[first + 1]) / 2), subject=name)
            write_trace(stage, name, chain, closed=closed, unsnapped=result.unsnapped_segments)
        save_layer(stage)
