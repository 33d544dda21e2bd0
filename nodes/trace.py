"""Snapping an artist's rough stroke onto the ink: drawing markers (paper §4.4).

The paper lets the cursor "snap onto nearby artwork" with contour tracing after Gleicher and
Mortensen and Barrett's intelligent scissors [8, 16]. Here the artwork is the scan's ink matte
(:func:`celtex.nodes.scan.ink_matte`), so the "edge" to follow is the centreline of a line of
ink, not an intensity edge:

1. :func:`scissors_cost` makes a cost image that is low along ink centrelines;
2. the stroke is clipped to the image (:func:`clip_stroke`): a character cropped by the frame
   has strokes that leave it, and the part inside is what can be traced;
3. near each stroke point every line of ink within ``snap_radius`` offers a candidate, its
   centre point nearest the stroke point (:func:`snap_candidates`): an artist's doubled
   line (a fender drawn twice, a sketchy contour) offers two, a single line one;
4. successive candidates are joined by the minimum-cost 8-connected path
   (``scipy.sparse.csgraph.dijkstra``) over a graph restricted to a band around the drawn
   segment, so the work per segment stays bounded and the path cannot wander to other lines;
   so are the candidates of every other point, a path passing the point between them by
   (:func:`_pass_paths`);
5. one candidate per stroke point is chosen for the whole stroke at once, by dynamic
   programming over the stroke (Viterbi): the cost of a choice is how far each chosen line
   lies from its stroke point (:data:`SNAP_DISTANCE_COST` per px), the blank paper the
   paths between them cross (:data:`PAPER_CROSSING_COST` per px, :data:`PAPER_STRETCH_COST`
   per stretch) and how far those paths turn (:data:`TURNING_COST` per radian,
   :func:`path_turning`: Mortensen and Barrett's smoothness, a line carries on the way it
   goes). Going from one line of a doubled pair to the other costs the paper between them
   twice or, where the two touch, a turn there and back; so the trace follows one line
   consistently, the one nearest the stroke overall, and never zig-zags across the paper
   between them. A stroke point may be passed by, the path running within ``snap_radius``
   of it, instead of anchored on a line near it: where a stroke point lies on the other
   line of a doubled pair, or on a branch, and the line followed has no candidate of its
   own there, the trace keeps to its line. With ``prefer`` the outer or the inner line is
   followed, kept to by each candidate's place among the lines near its point
   (:data:`PREFER_LINE_COST`), every point anchored and turns not costed;
6. the path round each anchor is re-routed along the line's centre
   (:func:`_reroute_at_anchors`), and out-and-back spikes are cut (:func:`remove_spikes`):
   a stroke point on a sharp corner, or on a line's overshoot past a corner, made the path
   run a few pixels out along the ink and back the same way, which no smooth curve follows
   (§4.2).

The result is a pixel chain at pixel centres, ordered from the stroke's start to its end, that
the fit (§4.2) approximates with a B-spline. Where no ink is near, the stroke is kept as drawn;
that stretch and any part outside the image are reported (:func:`trace_warnings`), so the
artist is told where.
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
from celtex.nodes.markers_layer import PREFER_ATTR, new_trace_layer, read_strokes, write_trace
from celtex.nodes.node_io import save_layer

__all__ = ["PREFERENCES", "TraceNode", "TraceResult", "clip_stroke", "remove_spikes", "scissors_cost",
           "snap_candidates", "trace_stroke", "trace_warnings"]

# The four "forward" neighbours of an 8-connected grid, (drow, dcol); the other four are
# the same edges seen from the far end (the graph is undirected).
_FORWARD = np.array([[0, 1], [1, -1], [1, 0], [1, 1]])

#: Cost per px of distance between a stroke point and a candidate line: which line a stroke
#: point means, where the paper crossed does not decide. Measured on the 14 JoSTC frames
#: (bench/bench_trace_lineart.py, 402 strokes 5-8 px off): 0.1 and 0.3 give the same traces;
#: 1.0 lets the stroke's jitter pull the trace over to the other line of a doubled pair
#: (9 switches, 11 px on the paper between, against 8 and 8; tests/test_trace.py fails at 1.0);
#: 0 leaves the choice to the anchors' own distance term, and one clean trace took another
#: line (15 px off its own). Before the line choice and the anchor were separated, 0.3 put
#: anchors on the near edge of thin lines (the JoSTC arm's max error 0.45 -> 1.48 px).
SNAP_DISTANCE_COST = 0.3

#: Cost per px of distance from the stroke point of where, on the chosen line, the path is
#: anchored: the line's cheapest pixel near the point. The path is then re-routed round the
#: anchor along the line's centre (:func:`_reroute_at_anchors`), so this only keeps the
#: anchor near the point: a stroke point on a sharp corner anchors on the corner (0.1 let it
#: slide 3 px into a 40-degree V, where the legs' ink merges; see tests/test_trace.py).
ANCHOR_DISTANCE_COST = 0.3

#: Cost per px of path off the ink (coverage below the ink threshold) between two chosen
#: candidates, and per stretch of paper crossed: what switching between the lines of a
#: doubled pair costs (twice: over and back). Measured as above: at 0.5 per px and nothing
#: per stretch, 21 of the 36 strokes over the rough frames' doubled lines switch line (56 px
#: on the paper between); at 2 and 10, 8 switch, each where the two lines touch (8 px).
PAPER_CROSSING_COST = 2.0
PAPER_STRETCH_COST = 10.0

#: Cost per radian that the path between two chosen candidates turns (:func:`path_turning`):
#: Mortensen and Barrett's smoothness term [16], "a high cost for sharp changes in boundary
#: direction". A line carries on the way it goes; a path that leaves one line of a doubled
#: pair for the other where the two touch turns there and back, one that takes a branch
#: turns off its line. Not with ``prefer``, where a candidate's place among the lines keeps
#: the trace to its line. Measured on the 14 JoSTC frames (bench/bench_trace_lineart.py, 3
#: strokes per line, stroke points passed by where cheaper): at 0, 7 of the 36 strokes over
#: the rough frames' doubled lines switch line (4 taken by side) and 4 of 150 over crowded
#: ones; at 1.5 and 2, 5 (3) and 1; at 3, 5 (3) and 0, and the single lines' d_ink mean
#: 0.276 -> 0.273 px rough, 0.257 -> 0.258 clean. Of strokes over two parallel lines touching
#: at a corner (tests/test_trace.py), at 1.5 19 of 30 still switch, at 3 none. The
#: price: a hairpin (pi, 9.4) costs less than any stretch of paper (PAPER_STRETCH_COST +
#: PAPER_CROSSING_COST per px), but a detour turning a full circle (2 pi, 18.8) costs more
#: than a gap of up to 4 px, so of a line bulging out beside a straighter line (a lens), the
#: straighter one is followed across a gap that short at its end.
TURNING_COST = 3.0

#: px: a path's turning is measured on the polygon within this distance of its pixels, so the
#: 45-degree steps of an 8-connected run along a straight line do not count as turns (0.8
#: and 1.25 measure as 1 does on the JoSTC frames, within one stroke; 1.25 no longer tells
#: the two touching lines' jog from a corner).
TURNING_TOLERANCE = 1.0

#: With ``prefer`` "outer" or "inner": cost per line between a candidate and the preferred
#: side (the outermost line costs nothing, the next one in this much, ...).
PREFER_LINE_COST = 5.0

#: At most this many candidate lines per stroke point (the cheapest).
MAX_CANDIDATES = 4

#: ``prefer`` values: the line nearest the stroke, or of a doubled line the one on the outer
#: or the inner side of the stroke (:func:`trace_stroke`).
PREFERENCES = ("nearest", "outer", "inner")


@dataclass(frozen=True)
class TraceResult:
    """A traced stroke.

    Attributes
    ----------
    chain
        float64 ``(N, 2)`` image-space points ``(x, y)`` at pixel centres, 8-connected
        (successive points differ by at most one pixel in x and in y), from the stroke's
        start to its end (a closed chain does not repeat its first point).
    snapped
        bool ``(N,)``: whether each chain point came from a segment snapped onto ink.
    unsnapped_segments
        Indices ``i`` of the stroke's segments (from stroke point ``i`` to ``i + 1``; for a
        closed stroke ``M - 1`` is the closing one) that found no ink within the band and
        were kept as drawn.
    closed
        Whether the chain is a loop: a closed stroke wholly inside the image.
    traced
        The stroke parameter range ``(s0, s1)`` that was traced, in stroke-point units
        (``s = i + f`` lies the fraction ``f`` along segment ``i``); ``(0, M - 1)`` (``(0, M)``
        closed) when the whole stroke lies in the image.
    outside
        Stroke parameter ranges ``(s0, s1)`` that lie outside the image (clipped away).
    dropped
        Parameter ranges of visible parts that were not traced: a stroke that leaves the
        image and comes back is traced along its longest visible part only.
    spikes
        Image positions ``(x, y)`` of the out-and-back spikes cut from the chain.
    """

    chain: np.ndarray
    snapped: np.ndarray
    unsnapped_segments: tuple[int, ...]
    closed: bool = False
    traced: tuple[float, float] = (0.0, 0.0)
    outside: tuple[tuple[float, float], ...] = ()
    dropped: tuple[tuple[float, float], ...] = ()
    spikes: tuple[tuple[float, float], ...] = ()

    @property
    def fully_snapped(self) -> bool:
        return not self.unsnapped_segments

    @property
    def clipped(self) -> bool:
        return bool(self.outside)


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


# --- the stroke against the image's edges --------------------------------------------------

def _inside_span(p0: np.ndarray, p1: np.ndarray, width: float, height: float) -> tuple[float, float] | None:
    """The part ``[t0, t1]`` of segment p0-p1 inside [0, width) x [0, height) (Liang-Barsky)."""
    t0, t1 = 0.0, 1.0
    d = p1 - p0
    for delta, start, low, high in ((d[0], p0[0], 0.0, width), (d[1], p0[1], 0.0, height)):
        if delta == 0.0:
            if not low <= start < high:
                return None
            continue
        a, b = (low - start) / delta, (high - start) / delta
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
    return (t0, t1) if t0 < t1 or (t0 == t1 and np.all(p0 == p1)) else None


def clip_stroke(stroke: np.ndarray, shape: tuple[int, int], *, closed: bool = False
                ) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """The parts of a stroke inside an image of ``shape`` (H, W), and the parts outside.

    Returns ``(inside, outside)``: lists of stroke parameter ranges ``(s0, s1)``, ``s = i + f``
    the fraction ``f`` along segment ``i`` (for a closed stroke, segment ``M - 1`` joins the
    last point to the first, and a range running through the first point ends past ``M``).
    A range ending on the image's edge ends a hair inside it, so every traced pixel is a
    pixel of the image.
    """
    stroke = np.asarray(stroke, dtype=np.float64)
    h, w = shape
    points = np.concatenate([stroke, stroke[:1]]) if closed else stroke
    count = len(points) - 1
    edge = 1e-6 * max(w, h)  # clipped ends strictly inside [0, w) x [0, h)
    inside: list[list[float]] = []
    for i in range(count):
        span = _inside_span(points[i], points[i + 1], w - edge, h - edge)
        if span is None:
            continue
        if inside and i + span[0] - inside[-1][1] < 1e-9:
            inside[-1][1] = i + span[1]
        else:
            inside.append([i + span[0], i + span[1]])
    if not inside:
        return [], [(0.0, float(count))]
    starts_in, ends_in = inside[0][0] < 1e-9, count - inside[-1][1] < 1e-9
    if not closed:
        bounds = [0.0] + [v for span in inside for v in span] + [float(count)]
        outside = [(a, b) for a, b in zip(bounds[::2], bounds[1::2]) if b - a > 1e-9]
        return [tuple(span) for span in inside], outside
    if len(inside) == 1 and starts_in and ends_in:
        return [(0.0, float(count))], []
    if len(inside) > 1 and starts_in and ends_in:
        last = inside.pop()
        inside[0] = [last[0], inside[0][1] + count]  # the part running through point 0
        inside.sort()
    outside = []
    for k, (_, end) in enumerate(inside):
        following = inside[(k + 1) % len(inside)][0] + (count if k == len(inside) - 1 else 0)
        if following - end > 1e-9:
            shift = count if end >= count else 0
            outside.append((end - shift, following - shift))
    return [tuple(span) for span in inside], outside


def _stroke_at(points: np.ndarray, s: float, closed: bool) -> np.ndarray:
    """The stroke's point at parameter ``s`` (stroke-point units)."""
    count = len(points) if closed else len(points) - 1
    if closed:
        s = s % count
    i = min(int(np.floor(s)), count - 1)
    a, b = points[i], points[(i + 1) % len(points)]
    return a + (s - i) * (b - a)


def _sub_stroke(points: np.ndarray, s0: float, s1: float, closed: bool) -> tuple[np.ndarray, list[int]]:
    """The stroke between parameters s0 < s1, as points, and per segment its stroke segment index."""
    count = len(points) if closed else len(points) - 1
    inner = list(range(int(np.floor(s0)) + 1, int(np.ceil(s1))))
    pts = [_stroke_at(points, s0, closed)] + [points[k % len(points)] for k in inner] + [_stroke_at(points, s1, closed)]
    segments = [int(np.floor(s0)) % count] + [k % count for k in inner]
    return np.array(pts), segments


# --- snapping: candidate lines near a stroke point ------------------------------------------

def _distance_to_segment(points: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Distance (px) of each of ``points`` (..., 2) to the segment p0-p1."""
    d = p1 - p0
    length2 = float(d @ d)
    t = np.clip(((points - p0) @ d) / length2, 0.0, 1.0) if length2 > 0 else np.zeros(points.shape[:-1])
    return np.linalg.norm(points - (p0 + t[..., None] * d), axis=-1)


def _segment_band(shape: tuple[int, int], p0: np.ndarray, p1: np.ndarray, radius: float) -> tuple[slice, slice, np.ndarray]:
    """The pixels whose centres lie within ``radius`` of segment p0-p1: a window and mask."""
    return _polyline_band(shape, np.array([p0, p1]), radius)


def _polyline_band(shape: tuple[int, int], points: np.ndarray, radius: float) -> tuple[slice, slice, np.ndarray]:
    """The pixels whose centres lie within ``radius`` of a polyline (k, 2): a window and mask."""
    lo = np.floor(points.min(axis=0) - radius).astype(int)
    hi = np.ceil(points.max(axis=0) + radius).astype(int) + 1
    col0, row0 = max(lo[0], 0), max(lo[1], 0)
    col1, row1 = min(hi[0], shape[1]), min(hi[1], shape[0])
    rows, cols = np.mgrid[row0:row1, col0:col1]
    centres = np.stack([cols + 0.5, rows + 0.5], axis=-1)
    distance = np.min([_distance_to_segment(centres, a, b) for a, b in zip(points[:-1], points[1:])], axis=0)
    return slice(row0, row1), slice(col0, col1), distance <= radius


def snap_candidates(point: np.ndarray, cost: np.ndarray, ink: np.ndarray, radius: float, *,
                    reach: np.ndarray | None = None, limit: int = MAX_CANDIDATES,
                    across_from: np.ndarray | None = None) -> list[tuple[int, int, float]]:
    """The lines of ink near a stroke point: ``(row, col, cost)`` per line, cheapest first.

    Within ``radius`` of ``point`` (or of the segment from ``point`` to ``reach``: a search
    stretched to one side), each line's anchor is a local minimum, over the ink, of
    :func:`scissors_cost` plus :data:`ANCHOR_DISTANCE_COST` per px from ``point``: the point
    of the line's centre nearest the stroke point. Two lines of a doubled pair give one
    each, and so do two lines meeting or touching within the disc (one piece of ink), where
    a rise of cost between them separates the minima; minima of one piece of ink closer
    than 3 px are one. With ``across_from`` (a unit direction: the stroke's, at its end
    points) only the pixels within 1 px of the line through ``point`` across that direction
    are considered, so a trace ends where the stroke does, not where the line nearby is
    darkest. A candidate's cost is :data:`SNAP_DISTANCE_COST` per px from ``point`` to the
    line's edge (its anchor less 1 px).
    """
    rows, cols, near = _segment_band(cost.shape, point, point if reach is None else reach, radius)
    local = near & ink[rows, cols]
    if not local.any():
        return []
    labels, _ = ndimage.label(local, structure=np.ones((3, 3)))
    r, c = np.mgrid[rows, cols]
    from_point = np.hypot(c + 0.5 - point[0], r + 0.5 - point[1])
    score = cost[rows, cols] + ANCHOR_DISTANCE_COST * from_point
    if across_from is not None:
        along = np.abs((np.stack([c + 0.5, r + 0.5], axis=-1) - point) @ across_from)
        score = score + np.where(along <= 1.0, 0.0, 1e3 + from_point)
    score = np.where(local, score, np.inf)
    minima = local & (score <= ndimage.minimum_filter(score, size=3, mode="constant", cval=np.inf))
    found: list[tuple[int, int, float]] = []
    taken: dict[int, list[np.ndarray]] = {}
    for k in np.argsort(score[minima]):
        row, col = np.nonzero(minima)[0][k], np.nonzero(minima)[1][k]
        piece, here = int(labels[row, col]), np.array([row, col])
        if any(np.abs(here - other).max() < 3 for other in taken.get(piece, [])):
            continue
        taken.setdefault(piece, []).append(here)
        found.append((int(row + rows.start), int(col + cols.start),
                      SNAP_DISTANCE_COST * max(0.0, float(from_point[row, col]) - 1.0)))
    found.sort(key=lambda item: item[2])
    return found[:limit]


def _turning(polygon: np.ndarray) -> float:
    """+1 or -1: the sign of the polygon's shoelace area (an open stroke closed by its chord)."""
    x, y = polygon[:, 0], polygon[:, 1]
    return 1.0 if float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) >= 0 else -1.0


def _outward_normals(points: np.ndarray, closed: bool, turning: float) -> np.ndarray:
    """Unit normals (M, 2) at the stroke points, pointing away from the region the stroke
    encloses (closed) or bends round (open), given the whole stroke's ``turning``."""
    if closed:
        ahead, behind = np.roll(points, -1, axis=0), np.roll(points, 1, axis=0)
    else:
        ahead = np.concatenate([points[1:], points[-1:]])
        behind = np.concatenate([points[:1], points[:-1]])
    tangent = ahead - behind
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    # for a positive shoelace area the outward side of a direction (dx, dy) is (dy, -dx)
    return turning * np.stack([tangent[:, 1], -tangent[:, 0]], axis=1)


# --- paths between candidates ---------------------------------------------------------------

def _band_graph(cost: np.ndarray, band: np.ndarray) -> tuple[sparse.csr_matrix, np.ndarray, np.ndarray, np.ndarray]:
    """The 8-connected graph of the ``band`` pixels: edge weight = step length × mean cost."""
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
    return graph, index, rows, cols


def _walk_back(predecessors: np.ndarray, source: int, target: int) -> np.ndarray | None:
    if source != target and predecessors[target] < 0:
        return None
    path = [target]  # a loop over the path's own pixels, not the image's
    while path[-1] != source:
        path.append(predecessors[path[-1]])
    return np.array(path[::-1])


def _drawn_pixels(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """The segment p0-p1 as an 8-connected run of pixels (rows, cols), as drawn."""
    a = np.floor(p0[::-1]).astype(int)
    b = np.floor(p1[::-1]).astype(int)
    steps = int(np.abs(b - a).max())
    t = np.linspace(0.0, 1.0, steps + 1)[:, None]
    return np.rint(a + t * (b - a)).astype(int)


def simplify_path(points: np.ndarray, tolerance: float) -> np.ndarray:
    """A polyline through some of ``points`` (n >= 1, 2) that no point is farther than
    ``tolerance`` from: Douglas and Peucker's recursive split of a span at its point farthest
    from the span's chord, while that is farther than ``tolerance``. Returns the indices
    kept, the first and last always among them."""
    points = np.asarray(points, dtype=np.float64)
    keep = np.zeros(len(points), dtype=bool)
    keep[[0, -1]] = True
    spans = [(0, len(points) - 1)]
    while spans:
        a, b = spans.pop()
        if b - a < 2:
            continue
        distance = _distance_to_segment(points[a + 1:b], points[a], points[b])
        farthest = a + 1 + int(np.argmax(distance))
        if distance.max() > tolerance:
            keep[farthest] = True
            spans += [(a, farthest), (farthest, b)]
    return np.flatnonzero(keep)


def path_turning(pixels: np.ndarray, *, tolerance: float = TURNING_TOLERANCE) -> float:
    """How far a pixel path turns, in radians: the summed absolute turn at the corners of the
    path simplified to within ``tolerance`` px (:func:`simplify_path`), so the steps of an
    8-connected run along a straight line (within a pixel of it) do not count.

    A straight run turns by 0, an L corner by pi/2, an out-and-back by pi whatever its length,
    a jog from one of two parallel lines to the other by twice the angle it crosses at.
    """
    points = np.asarray(pixels, dtype=np.float64)
    if len(points) < 3:
        return 0.0
    corners = points[simplify_path(points, tolerance)]
    steps = np.diff(corners, axis=0)
    heading = np.arctan2(steps[:, 0], steps[:, 1])
    return float(np.abs(np.angle(np.exp(1j * np.diff(heading)))).sum())


@dataclass
class _Segment:
    """The paths between every candidate of one stroke point and every one of the next (or, a
    pass, of the point after next: the one between is passed by, not anchored)."""

    paths: dict[tuple[int, int], np.ndarray]      # (a, b) -> (n, 2) rows, cols
    crossing: np.ndarray                           # (A, B) cost of the paper each path crosses
    drawn: np.ndarray                              # (A, B) bool: kept as drawn (no ink)
    turning: np.ndarray | None = None              # (A, B) radians each path turns (path_turning)
    passed: np.ndarray | None = None               # (A, B) a pass: the cost of the point passed by

    @property
    def cost(self) -> np.ndarray:
        """(A, B): what taking each path costs the trace (paper, turning, a point passed by)."""
        total = self.crossing
        if self.turning is not None:
            total = total + TURNING_COST * self.turning
        if self.passed is not None:
            total = total + self.passed
        return total


def _ink_paths(cost, ink, walk, starts, ends, band_radius, max_gap_fraction):
    """Minimum-cost paths within the band round the polyline ``walk`` from each of ``starts``
    to each of ``ends`` (candidates ``(row, col, cost)``; None, a point kept as drawn, has
    none), kept where at most ``max_gap_fraction`` of a path's pixels are off the ink: the
    paths by pair, and per pair the paper it crosses and how far it turns (0 where none)."""
    paths, crossing = {}, np.zeros((len(starts), len(ends)))
    turning = np.zeros((len(starts), len(ends)))
    pairs = [(a, b) for a in range(len(starts)) for b in range(len(ends))
             if starts[a] is not None and ends[b] is not None]
    if not pairs:
        return paths, crossing, turning
    # wide enough to hold every candidate (a search stretched by ``prefer`` reaches farther)
    anchors = np.array([[c[1] + 0.5, c[0] + 0.5] for c in (*starts, *ends) if c is not None])
    reach = np.min([_distance_to_segment(anchors, a, b) for a, b in zip(walk[:-1], walk[1:])], axis=0)
    rows, cols, band = _polyline_band(cost.shape, walk, max(band_radius, float(reach.max()) + 1.5))
    graph, index, band_rows, band_cols = _band_graph(cost[rows, cols], band)
    sources = sorted({a for a, _ in pairs})
    local = [index[starts[a][0] - rows.start, starts[a][1] - cols.start] for a in sources]
    _, predecessors = csgraph.dijkstra(graph, directed=False, indices=local, return_predecessors=True)
    for a, b in pairs:
        target = index[ends[b][0] - rows.start, ends[b][1] - cols.start]
        found = _walk_back(predecessors[sources.index(a)], local[sources.index(a)], target)
        if found is None:
            continue
        path = np.stack([band_rows[found] + rows.start, band_cols[found] + cols.start], axis=1)
        off_ink = ~ink[path[:, 0], path[:, 1]]
        if np.mean(off_ink) <= max_gap_fraction:
            paths[a, b] = path
            stretches = np.count_nonzero(np.diff(off_ink.astype(np.int8)) == 1) + int(off_ink[0])
            crossing[a, b] = PAPER_CROSSING_COST * np.count_nonzero(off_ink) + PAPER_STRETCH_COST * stretches
            turning[a, b] = path_turning(path)
    return paths, crossing, turning


def _segment_paths(cost, ink, p0, p1, starts, ends, band_radius, max_gap_fraction, *, turns: bool = True) -> _Segment:
    """Minimum-cost paths within the band round p0-p1 from each of ``starts`` to each of
    ``ends`` (candidates ``(row, col, cost)``, or None for a point kept as drawn); a pair
    with no path on the ink is kept as drawn (a straight run, all of it paper). With
    ``turns`` false, how far the paths turn is left out of their cost."""
    paths, crossing, turning = _ink_paths(cost, ink, np.array([p0, p1]), starts, ends, band_radius, max_gap_fraction)
    drawn = np.zeros((len(starts), len(ends)), dtype=bool)
    for a in range(len(starts)):
        for b in range(len(ends)):
            if (a, b) in paths:
                continue
            start = p0 if starts[a] is None else np.array([starts[a][1] + 0.5, starts[a][0] + 0.5])
            end = p1 if ends[b] is None else np.array([ends[b][1] + 0.5, ends[b][0] + 0.5])
            path = _drawn_pixels(start, end)
            paths[a, b] = path
            drawn[a, b] = True
            crossing[a, b] = PAPER_CROSSING_COST * len(path) + PAPER_STRETCH_COST
    return _Segment(paths, crossing, drawn, turning if turns else None)


def _pass_paths(cost, ink, p0, via, p1, starts, ends, band_radius, max_gap_fraction, snap_radius) -> _Segment:
    """Paths from each of ``starts`` (candidates of p0) to each of ``ends`` (of p1) that pass
    the stroke point ``via`` between them by, within the band round p0-via-p1: the trace need
    not anchor on a line near every stroke point, only pass within ``snap_radius`` of it.

    A stroke point on the other line of a doubled pair, or on a branch, where the line the
    stroke follows passes a few px off without a candidate of its own (where a branch leaves
    it, its nearest point is the junction, no minimum), is passed by on that line. Passing
    costs what a candidate there would: :data:`SNAP_DISTANCE_COST` per px from ``via`` to the
    path less 1 px (``passed``); a pair with no path on the ink, or one passing farther than
    ``snap_radius``, cannot be taken (infinite cost).
    """
    paths, crossing, turning = _ink_paths(cost, ink, np.array([p0, via, p1]), starts, ends, band_radius,
                                          max_gap_fraction)
    passed = np.full((len(starts), len(ends)), np.inf)
    for (a, b), path in paths.items():
        distance = float(np.hypot(path[:, 1] + 0.5 - via[0], path[:, 0] + 0.5 - via[1]).min())
        if distance <= snap_radius:
            passed[a, b] = SNAP_DISTANCE_COST * max(0.0, distance - 1.0)
    return _Segment(paths, crossing, np.zeros(passed.shape, dtype=bool), turning, passed)


def _lateral_ranks(found: list, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Each candidate's place in the order of the candidates across the stroke (along ``normal``)."""
    if found[0] is None:
        return np.zeros(1, dtype=int)
    offsets = [(np.array([c + 0.5, r + 0.5]) - point) @ normal for r, c, _ in found]
    return np.argsort(np.argsort(offsets))


def _choose(unary: list[np.ndarray], segments: list[_Segment],
            passes: list[_Segment] | None = None) -> tuple[list[int], float]:
    """The candidate per stroke point minimising the summed unary and path costs (Viterbi).

    From each point the trace goes to the next (``segments[i]``: point i to i + 1) or, with
    ``passes``, past the next to the one after (``passes[i]``: point i to i + 2, the point
    between passed by, its choice -1), so the first and last points are always anchored and
    no two points in a row are passed. Returns the choice per point and its total cost; of
    equal totals, anchoring on the point is taken over passing it.
    """
    best = [np.asarray(unary[0], dtype=np.float64)]
    back: list[tuple[np.ndarray, np.ndarray] | None] = [None]
    for j in range(1, len(unary)):
        options = best[j - 1][:, None] + segments[j - 1].cost
        came = np.argmin(options, axis=0)
        value = options.min(axis=0)
        origin = np.full(len(value), j - 1)
        if passes is not None and j >= 2:
            over = best[j - 2][:, None] + passes[j - 2].cost
            better = over.min(axis=0) < value
            came = np.where(better, np.argmin(over, axis=0), came)
            value = np.where(better, over.min(axis=0), value)
            origin = np.where(better, j - 2, origin)
        best.append(value + unary[j])
        back.append((origin, came))
    choice = [-1] * len(unary)
    j, c = len(unary) - 1, int(np.argmin(best[-1]))
    total = float(best[-1][c])
    while True:
        choice[j] = c
        if j == 0:
            return choice, total
        origin, came = back[j]
        j, c = int(origin[c]), int(came[c])


# --- through the anchors ---------------------------------------------------------------------

def _reroute_at_anchors(pixels: np.ndarray, snapped: np.ndarray, joints: list[int], cost: np.ndarray,
                        ink: np.ndarray, *, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """The chain with the path round each anchor re-routed along the line's centre.

    The anchors choose the line; the path need not pass through their very pixel. Between
    the middles of the two segments meeting at an anchor, the path is replaced by the
    cheapest path on the ink within :data:`REROUTE_TUBE` px of it (at the chain's two ends,
    from the cheapest such pixel near the end anchor), where that moves no pixel more than
    :data:`REROUTE_LIMIT`. That straightens the dent an anchor off a thick line's centre
    makes. Stretches kept as drawn are left as they are.

    ``joints`` are the chain indices of the stroke points' anchors, first and last included
    (for a loop the last is the chain's end, a repeat of its start). Returns the pixels and
    their snapped flags.
    """
    pixels, snapped = np.asarray(pixels), np.asarray(snapped)
    if closed:  # start the loop in the middle of its first segment: every anchor is then interior
        n, start = len(pixels) - 1, (joints[0] + joints[1]) // 2
        order = np.r_[start:n, 0:start + 1]
        pixels, snapped = pixels[order], snapped[order]
        joints = sorted({(j - start) % n for j in joints[:-1]} | {0, n})
    # windows: chain index ranges [lo, hi] re-routed with the ends free (open ends) or held
    mids = [(a + b) // 2 for a, b in zip(joints[:-1], joints[1:])]
    bounds = [0, *mids, len(pixels) - 1]
    out_pixels, out_snapped = [pixels[:1]], [snapped[:1]]
    for k, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:])):
        window = pixels[lo:hi + 1]
        free_start, free_end = not closed and k == 0, not closed and k == len(bounds) - 2
        path = None
        if hi - lo >= 2 and snapped[lo:hi + 1].all():
            path = _tube_path(cost, ink, window, free_start=free_start, free_end=free_end)
        if path is None:
            out_pixels.append(window[1:])
            out_snapped.append(snapped[lo + 1:hi + 1])
            continue
        if np.abs(window[:, None, :] - path[None, :, :]).max(axis=2).min(axis=1).max() > REROUTE_LIMIT:
            out_pixels.append(window[1:])
            out_snapped.append(snapped[lo + 1:hi + 1])
            continue
        if free_start:
            out_pixels[0] = path[:1]
        out_pixels.append(path[1:])
        out_snapped.append(np.ones(len(path) - 1, dtype=bool))
    pixels, snapped = np.concatenate(out_pixels), np.concatenate(out_snapped)
    if closed and len(pixels) > 2 and np.array_equal(pixels[0], pixels[-1]):
        pixels, snapped = pixels[:-1], snapped[:-1]
    return pixels, snapped


#: px: round an anchor, the path may leave the first path by this much (:func:`_reroute_at_anchors`).
REROUTE_TUBE = 2.0

#: px: a re-routed path is taken only if no pixel of the first path is farther than this
#: from it; cutting more would round off a sharp corner drawn in ink (a V's legs merge near
#: its tip), which :func:`remove_spikes` leaves alone unless the legs truly retrace.
REROUTE_LIMIT = 2


def _tube_path(cost: np.ndarray, ink: np.ndarray, window: np.ndarray, *, free_start: bool = False,
               free_end: bool = False) -> np.ndarray | None:
    """The cheapest 8-connected path (rows, cols) from ``window[0]`` to ``window[-1]`` through
    ``window``'s pixels and the ink within :data:`REROUTE_TUBE` px of them (never across
    paper, so the tip of a sharp V stays); a free end starts (or ends) at the cheapest such
    pixel within that distance of it instead."""
    pad = int(np.ceil(REROUTE_TUBE)) + 1
    lo = np.maximum(window.min(axis=0) - pad, 0)
    hi = np.minimum(window.max(axis=0) + pad + 1, cost.shape)
    marked = np.ones(tuple(hi - lo), dtype=bool)
    marked[window[:, 0] - lo[0], window[:, 1] - lo[1]] = False
    tube = ~marked | (ndimage.distance_transform_edt(marked) <= REROUTE_TUBE) & ink[lo[0]:hi[0], lo[1]:hi[1]]
    local = cost[lo[0]:hi[0], lo[1]:hi[1]]
    graph, index, rows, cols = _band_graph(local, tube)

    def end(pixel: np.ndarray, free: bool) -> int:
        if not free:
            return int(index[tuple(pixel - lo)])
        near = np.hypot(rows - (pixel[0] - lo[0]), cols - (pixel[1] - lo[1])) <= REROUTE_TUBE
        candidates = np.nonzero(near)[0]
        return int(candidates[np.argmin(local[rows[candidates], cols[candidates]])])

    source, target = end(window[0], free_start), end(window[-1], free_end)
    _, predecessors = csgraph.dijkstra(graph, directed=False, indices=source, return_predecessors=True)
    found = _walk_back(predecessors, source, target)
    if found is None:
        return None
    return np.stack([rows[found] + lo[0], cols[found] + lo[1]], axis=1)


# --- cleaning the chain -------------------------------------------------------------------

def remove_spikes(pixels: np.ndarray, *, closed: bool = False) -> tuple[np.ndarray, list[int]]:
    """Cut out-and-back spikes from an 8-connected pixel chain (rows, cols).

    A spike is where the chain runs out and comes back the same way: on both sides of a tip
    the chain's pixels are pairwise neighbours (or the same pixel) for at least two steps.
    The two legs are zipped together from the tip while they stay neighbours, and what lies
    between the zip's ends is cut, so the chain stays 8-connected, however long the legs (a
    stretch of line run along and back is of no use to a marker: a 13-px out-and-back, where
    a stroke point sat in the V between the JoSTC arm's finger and hand, failed the fit) and
    at an open chain's ends too (a hook where the stroke's end doubles back).

    Returns the kept pixels' indices into ``pixels`` (in order) and the tips of the spikes
    cut that were 3 px long or more (shorter ones are the tip of a sharp corner, where a V's
    legs share their pixels: not worth a word to the artist).
    """
    pixels = np.asarray(pixels)
    keep = list(range(len(pixels)))
    tips: list[int] = []
    m = 0 if closed else 1
    while len(keep) >= 5 and m < len(keep) - (0 if closed else 1):
        n = len(keep)

        def near(a: int, b: int) -> bool:
            return int(np.abs(pixels[keep[a % n]] - pixels[keep[b % n]]).max()) <= 1

        a, b = m - 1, m + 1
        if not near(a, b):
            m += 1
            continue
        while True:
            for na, nb in ((a - 1, b + 1), (a - 1, b), (a, b + 1)):
                inside = (nb - na < n - 2) if closed else (na >= 0 and nb < n)
                if inside and near(na, nb):
                    a, b = na, nb
                    break
            else:
                break
        reach = max(m - a, b - m)
        if reach < 2:
            m += 1
            continue
        if reach >= 3:
            tips.append(keep[m % n])
        cut = {k % n for k in range(a + 1, b)}
        if np.array_equal(pixels[keep[a % n]], pixels[keep[b % n]]):
            cut.add(b % n)
        resume = keep[a % n]
        keep = [k for j, k in enumerate(keep) if j not in cut]
        m = max(keep.index(resume), 0 if closed else 1)
    return np.array(keep, dtype=np.int64), tips


# --- the trace ---------------------------------------------------------------------------------

def trace_stroke(
    coverage: np.ndarray,
    stroke: np.ndarray,
    *,
    closed: bool = False,
    band_radius: float = 12.0,
    snap_radius: float = 10.0,
    prefer: str = "nearest",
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
        Points may lie outside the image: the stroke is clipped to it (:func:`clip_stroke`)
        and its longest part inside is traced.
    closed
        The stroke is a loop: its last point joins its first. The chain then does not
        repeat its first point (unless clipping cut the loop open, see ``TraceResult.closed``).
    band_radius
        Paths between successive stroke points stay within this distance (px) of the drawn
        segment between them.
    snap_radius
        A stroke point snaps to a line of ink (coverage ≥ ``ink_threshold``) within this
        distance (px), or is passed by within it; see :func:`snap_candidates`.
    prefer
        Which line of a doubled line to follow (:data:`PREFERENCES`): ``"nearest"`` the one
        nearest the stroke; ``"outer"`` / ``"inner"`` the one farthest to the outer / inner
        side (away from / towards the region the stroke encloses or, open, bends round).
        The search for lines then reaches half ``snap_radius`` farther to that side, and each
        line between a candidate and that side costs :data:`PREFER_LINE_COST`. That place
        among the lines near each point decides the line, so every stroke point is then
        anchored on one (none is passed by) and the paths' turns cost nothing.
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
        The chain, per-point snapped flags, the segments kept as drawn, what was clipped.
    """
    coverage = np.asarray(coverage, dtype=np.float64)
    stroke = np.asarray(stroke, dtype=np.float64)
    if coverage.ndim != 2:
        raise ValueError(f"coverage must be (height, width), got shape {coverage.shape}")
    if stroke.ndim != 2 or stroke.shape[1] != 2 or len(stroke) < 2:
        raise ValueError(f"a stroke must be (M, 2) points with M >= 2, got shape {stroke.shape}")
    if not np.isfinite(stroke).all():
        raise ValueError("the stroke holds NaN or infinite coordinates")
    if not 0 < snap_radius <= band_radius:
        raise ValueError(f"need 0 < snap_radius <= band_radius, got {snap_radius} and {band_radius}")
    if prefer not in PREFERENCES:
        raise ValueError(f"prefer must be one of {PREFERENCES}, got {prefer!r}")
    if cost is None:
        cost = scissors_cost(coverage, blur_sigma=blur_sigma, centre_weight=centre_weight)
    elif np.shape(cost) != coverage.shape:
        raise ValueError(f"cost must have the coverage's shape {coverage.shape}, got {np.shape(cost)}")
    count = len(stroke) if closed else len(stroke) - 1
    inside, outside = clip_stroke(stroke, coverage.shape, closed=closed)
    if not inside:
        raise ValueError(f"the stroke lies wholly outside the {coverage.shape[1]}x{coverage.shape[0]} image")
    lengths = [np.linalg.norm(np.diff(_sub_stroke(stroke, a, b, closed)[0], axis=0), axis=1).sum()
               for a, b in inside]
    traced = inside[int(np.argmax(lengths))]
    dropped = tuple(r for r in inside if r != traced)
    loop = closed and not outside
    if loop:
        points, seg_index = stroke, list(range(count))
        walk = np.concatenate([stroke, stroke[:1]])
    else:
        walk, seg_index = _sub_stroke(stroke, traced[0], traced[1], closed)
        points = walk
    normals = _outward_normals(points, loop, _turning(stroke))
    if loop:
        normals = np.concatenate([normals, normals[:1]])
    ink = coverage >= ink_threshold
    side = {"nearest": 0.0, "outer": 1.0, "inner": -1.0}[prefer]
    candidates = []
    for i, (point, normal) in enumerate(zip(walk, normals)):
        at_end = not loop and i in (0, len(walk) - 1)
        found = snap_candidates(point, cost, ink, snap_radius, reach=point + side * 0.5 * snap_radius * normal,
                                across_from=np.array([-normal[1], normal[0]]) if at_end else None)
        candidates.append(found if found else [None])
    if loop:
        candidates[-1] = candidates[0]  # the loop ends where it starts
    # with ``prefer`` a candidate's place among the lines decides the line, and the paths'
    # turns are left out: its traces are those it made before paths cost their turns
    segments = [_segment_paths(cost, ink, walk[i], walk[i + 1], candidates[i], candidates[i + 1],
                               band_radius, max_gap_fraction, turns=not side) for i in range(len(walk) - 1)]
    unary = [np.array([0.0 if c is None else c[2] for c in found]) for found in candidates]
    if side:
        # rank 0: the line farthest to the preferred side
        unary = [u + PREFER_LINE_COST * _lateral_ranks(found, point, -side * normal)
                 for u, found, point, normal in zip(unary, candidates, walk, normals)]
    # a point may be passed by rather than anchored; not with ``prefer``, which weighs a
    # candidate's place among the lines near its point
    passes = None if side else [
        _pass_paths(cost, ink, walk[i], walk[i + 1], walk[i + 2], candidates[i], candidates[i + 2], band_radius,
                    max_gap_fraction, snap_radius) for i in range(len(walk) - 2)]
    if loop:
        # the first and last stroke points are one: choose it by trying each of its candidates
        best = None
        for k in range(len(candidates[0])):
            pinned = [np.where(np.arange(len(unary[0])) == k, unary[0], np.inf)] + unary[1:-1] + [
                np.where(np.arange(len(unary[-1])) == k, 0.0, np.inf)]
            choice, total = _choose(pinned, segments, passes)
            if best is None or total < best[0]:
                best = (total, choice)
        choice = best[1]
    else:
        choice, _ = _choose(unary, segments, passes)

    anchored = [i for i, c in enumerate(choice) if c >= 0]
    pieces, flags, unsnapped, joints = [], [], [], [0]
    for i, j in zip(anchored[:-1], anchored[1:]):
        link = segments[i] if j == i + 1 else passes[i]
        path = link.paths[choice[i], choice[j]]
        is_drawn = bool(link.drawn[choice[i], choice[j]])  # a pass is never kept as drawn
        if is_drawn:
            unsnapped.append(seg_index[i])
        if pieces:
            path = path[1:]  # the joint is the previous piece's last pixel
        pieces.append(path)
        flags.append(np.full(len(path), not is_drawn))
        joints.append(joints[-1] + len(path) - (1 if len(pieces) == 1 else 0))
    pixels = np.concatenate(pieces)
    snapped = np.concatenate(flags)
    pixels, snapped = _reroute_at_anchors(pixels, snapped, joints, cost, ink, closed=loop)
    keep, tips = remove_spikes(pixels, closed=loop)
    spikes = tuple((float(pixels[t, 1] + 0.5), float(pixels[t, 0] + 0.5)) for t in tips)
    pixels, snapped = pixels[keep], snapped[keep]
    return TraceResult(
        chain=pixels[:, ::-1].astype(np.float64) + 0.5,
        snapped=snapped,
        unsnapped_segments=tuple(sorted(set(unsnapped))),
        closed=loop,
        traced=(float(traced[0]), float(traced[1])),
        outside=tuple(outside),
        dropped=dropped,
        spikes=spikes,
    )


# --- what to tell the artist -----------------------------------------------------------------

def _points_phrase(s0: float, s1: float, count: int, closed: bool) -> str:
    """``stroke points 3-5`` for the stroke points spanning parameters s0..s1."""
    a, b = int(np.floor(s0 + 1e-9)), int(np.ceil(s1 - 1e-9))
    if closed:
        a, b = a % count, b % count
    return f"stroke points {a}-{b}" if a != b else f"stroke point {a}"


def trace_warnings(result: TraceResult, stroke: np.ndarray, *, closed: bool = False,
                   shape: tuple[int, int] | None = None) -> list[tuple[str, tuple[float, float]]]:
    """What an artist should know about a trace, as ``(text, (x, y))``: each stretch of the
    stroke that found no ink (kept as drawn; the place is its middle), each part outside
    the image (the place is where the stroke leaves it), each visible part not traced."""
    stroke = np.asarray(stroke, dtype=np.float64)
    count = len(stroke) if closed else len(stroke) - 1
    messages = []
    runs: list[list[int]] = []
    for i in result.unsnapped_segments:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    if closed and len(runs) > 1 and runs[0][0] == 0 and runs[-1][-1] == count - 1:
        runs[0] = runs.pop() + runs[0]
    for run in runs:
        s0, s1 = run[0], run[0] + len(run)
        x, y = _stroke_at(stroke, (s0 + s1) / 2, closed)
        messages.append((f"no ink near {_points_phrase(s0, s1, count, closed)} (around x={x:.0f}, y={y:.0f}); "
                         "that stretch is kept as drawn", (float(x), float(y))))
    size = f"the {shape[1]}x{shape[0]} image" if shape else "the image"
    for s0, s1 in result.outside:
        (x0, y0), (x1, y1) = _stroke_at(stroke, s0, closed), _stroke_at(stroke, s1, closed)
        if not closed and s0 <= 0.0:
            where, text = (x1, y1), f"starts outside {size} and enters it at x={x1:.0f}, y={y1:.0f}"
        elif not closed and s1 >= count:
            where, text = (x0, y0), f"runs out of {size} at x={x0:.0f}, y={y0:.0f}"
        else:
            where, text = (x0, y0), (f"leaves {size} at x={x0:.0f}, y={y0:.0f} and comes back at "
                                     f"x={x1:.0f}, y={y1:.0f}")
        messages.append((f"the stroke {text} ({_points_phrase(s0, s1, count, closed)} lie outside); "
                         "only the part inside is traced", (float(where[0]), float(where[1]))))
    for s0, s1 in result.dropped:
        x, y = _stroke_at(stroke, s0, closed)
        messages.append((f"the part inside the image along {_points_phrase(s0, s1, count, closed)} (from "
                         f"x={x:.0f}, y={y:.0f}) is not traced: a stroke is one curve and its longest part "
                         "inside was taken; split the stroke to keep both", (float(x), float(y))))
    if closed and result.outside:
        x, y = _stroke_at(stroke, result.outside[0][0], closed)
        messages.append(("the closed stroke is cut open by the image's edge and traced as an open curve",
                         (float(x), float(y))))
    return messages


class TraceNode(NodeType):
    """Step (d): the artist's rough strokes snapped onto the ink (§4.4)."""

    name = "trace"
    version = 4  # 4: paths cost their turning, stroke points may be passed by (one line on doubled lines)
    doc = "Snap the artist's rough strokes to the ink with intelligent scissors, giving pixel chains (§4.4)."
    inputs = (Input("ink", INK, "the drawing's ink matte from scan"),)
    params = (
        Param("strokes", "prim", None, "scope of the strokes: linear BasisCurves in image pixels, time-sampled"),
        Param("band_radius", "float", 12.0, "a traced path stays this close (px) to the drawn stroke", range=(1.0, None)),
        Param("snap_radius", "float", 10.0, "a stroke point snaps to ink this close (px), or the trace passes it "
              "this close", range=(0.0, None)),
        Param("prefer", "token", "nearest", "of a doubled line, follow the line nearest the stroke, or the outer "
              f"or inner one; a stroke's own {PREFER_ATTR} overrides it", choices=PREFERENCES),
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
        strokes_path = ctx.params["strokes"]
        for name, (xy, closed) in read_strokes(ctx.stage(), strokes_path, ctx.frame).items():
            distinct = len(np.unique(xy, axis=0))
            if distinct < 2:  # checked before closing: a closed one-point stroke is no curve either
                raise BadInput(f"stroke {strokes_path}/{name} has {distinct} distinct point(s); a stroke needs two")
            prefer = _stroke_preference(ctx.stage(), f"{strokes_path}/{name}", ctx.params["prefer"])
            try:
                result = trace_stroke(coverage, xy, closed=closed, band_radius=ctx.params["band_radius"],
                                      snap_radius=ctx.params["snap_radius"], prefer=prefer, cost=cost)
            except ValueError as exc:  # wholly outside the image
                raise BadInput(f"stroke {strokes_path}/{name}: {exc}") from None
            for text, where in trace_warnings(result, xy, closed=closed, shape=coverage.shape):
                ctx.warn(text, where=where, subject=name)
            write_trace(stage, name, result.chain, closed=result.closed, unsnapped=result.unsnapped_segments)
        save_layer(stage)


def _stroke_preference(stage, path: str, default: str) -> str:
    """A stroke's own ``celtex:prefer`` (nearest, outer, inner), else the node's."""
    attr = stage.GetPrimAtPath(path).GetAttribute(PREFER_ATTR)
    value = attr.Get() if attr and attr.HasAuthoredValue() else default
    if value not in PREFERENCES:
        raise BadInput(f"stroke {path}: {PREFER_ATTR} is {value!r}; one of {', '.join(PREFERENCES)}")
    return str(value)
