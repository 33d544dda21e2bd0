"""Reference centrelines of real line art, found from the ink alone (not by the trace).

The trace (``celtex.nodes.trace``) is measured against lines taken from the drawing itself:

1. the ink (coverage ≥ 0.5) is thinned to a one-pixel skeleton (Zhang and Suen's thinning,
   "A fast parallel algorithm for thinning digital patterns", CACM 1984), spurs pruned;
2. the skeleton is cut at its junctions into branches, each an ordered run of pixels: one
   line of the drawing between two meeting points;
3. each branch point is moved across the line to the coverage-weighted centroid of the
   line's cross-section (sampled along the branch's normal), which puts it on the line's
   centre to a fraction of a pixel.

Nothing here uses the trace's cost image or its snapping, so a trace that lands on these
centrelines has found the ink by its own means. Shared by tests/test_trace_real_ink.py and
bench/bench_trace_lineart.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from celtex.nodes.imageio import read_image
from celtex.nodes.scan import ink_matte

# The 8 neighbours in Zhang and Suen's order P2..P9 (clockwise from north), (drow, dcol).
_RING = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))


def scan_coverage(path: Path) -> np.ndarray:
    """The ink coverage (H, W) of a line-art file at the scan node's default levels."""
    image = read_image(path)
    return ink_matte(image.pixels, colourspace=image.colourspace)[..., 3].astype(np.float64)


def _neighbours(mask: np.ndarray) -> list[np.ndarray]:
    padded = np.pad(mask, 1)
    h, w = mask.shape
    return [padded[1 + dr:1 + dr + h, 1 + dc:1 + dc + w] for dr, dc in _RING]


def thin(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning of a boolean image to an 8-connected one-pixel skeleton."""
    skeleton = np.asarray(mask, dtype=bool).copy()
    while True:
        changed = False
        for step in (0, 1):
            p = _neighbours(skeleton)
            count = sum(n.astype(int) for n in p)
            ring = p + p[:1]
            transitions = sum((~ring[k] & ring[k + 1]).astype(int) for k in range(8))
            p2, p4, p6, p8 = p[0], p[2], p[4], p[6]
            if step == 0:
                side = ~(p2 & p4 & p6) & ~(p4 & p6 & p8)
            else:
                side = ~(p2 & p4 & p8) & ~(p2 & p6 & p8)
            remove = skeleton & (count >= 2) & (count <= 6) & (transitions == 1) & side
            if remove.any():
                skeleton &= ~remove
                changed = True
        if not changed:
            return _drop_staircase_corners(skeleton)


def _drop_staircase_corners(skeleton: np.ndarray) -> np.ndarray:
    """Remove every pixel whose neighbours stay 8-connected without it (the inner corners
    of the thinning's staircases), one at a time, so a line is one pixel wide: its pixels
    have two neighbours, its ends one, and only real junctions more."""
    skeleton = skeleton.copy()
    h, w = skeleton.shape
    changed = True
    while changed:
        changed = False
        for r, c in zip(*np.nonzero(skeleton)):
            near = [(dr, dc) for dr, dc in _RING
                    if 0 <= r + dr < h and 0 <= c + dc < w and skeleton[r + dr, c + dc]]
            if len(near) >= 2 and _connected(near):
                skeleton[r, c] = False
                changed = True
    return skeleton


def _connected(offsets: list[tuple[int, int]]) -> bool:
    """Whether these neighbour positions of one pixel are 8-connected among themselves."""
    reached, frontier = {offsets[0]}, [offsets[0]]
    while frontier:
        a = frontier.pop()
        for b in offsets:
            if b not in reached and max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1:
                reached.add(b)
                frontier.append(b)
    return len(reached) == len(offsets)


def _degree(skeleton: np.ndarray) -> np.ndarray:
    return sum(n.astype(int) for n in _neighbours(skeleton)) * skeleton


def _walk(component: np.ndarray) -> np.ndarray:
    """The pixels (rows, cols) of a one-pixel-wide path, in order from one end."""
    pixels = {(int(r), int(c)) for r, c in zip(*np.nonzero(component))}
    def near(p):
        return [(p[0] + dr, p[1] + dc) for dr, dc in _RING if (p[0] + dr, p[1] + dc) in pixels]
    ends = [p for p in pixels if len(near(p)) <= 1]
    start = min(ends) if ends else min(pixels)
    order, seen = [start], {start}
    while True:
        step = [q for q in near(order[-1]) if q not in seen]
        if not step:
            return np.array(order)
        # prefer the 4-neighbour, so a diagonal shortcut never skips a pixel of the path
        step.sort(key=lambda q: abs(q[0] - order[-1][0]) + abs(q[1] - order[-1][1]))
        order.append(step[0])
        seen.add(step[0])


def _prune(skeleton: np.ndarray, spur_length: int) -> np.ndarray:
    """The skeleton without spurs (runs from a free end to a junction shorter than
    ``spur_length``): the thinning's whiskers at line ends and corners, not lines."""
    skeleton = skeleton.copy()
    for _ in range(3):
        degree = _degree(skeleton)
        labels, n = ndimage.label(skeleton & (degree <= 2), structure=np.ones((3, 3)))
        sizes = ndimage.sum(np.ones_like(labels), labels, index=np.arange(1, n + 1))
        ends = ndimage.sum(degree == 1, labels, index=np.arange(1, n + 1))
        near_junction = ndimage.maximum_filter((degree >= 3).astype(int), 3)
        junction_touch = ndimage.maximum(near_junction, labels, index=np.arange(1, n + 1))
        spurs = [k + 1 for k in range(n) if sizes[k] < spur_length and ends[k] >= 1 and junction_touch[k]]
        if not spurs:
            break
        skeleton &= ~np.isin(labels, spurs)
        skeleton = _drop_staircase_corners(skeleton)
    return skeleton


def branches(skeleton: np.ndarray, *, spur_length: int = 10) -> list[np.ndarray]:
    """The skeleton cut at its junctions: ordered pixel runs (rows, cols), longest first."""
    skeleton = _prune(skeleton, spur_length)
    degree = _degree(skeleton)
    labels, n = ndimage.label(skeleton & (degree <= 2), structure=np.ones((3, 3)))
    runs = [_walk(labels == k) for k in range(1, n + 1)]
    return sorted(runs, key=len, reverse=True)


def through_lines(skeleton: np.ndarray, *, spur_length: int = 10, max_turn: float = 30.0,
                  ambiguity: float = 20.0, look: int = 8) -> list[tuple[np.ndarray, np.ndarray]]:
    """Lines of the drawing followed straight through junctions: ``(pixels, at_junction)``
    per line, longest first; ``pixels`` (rows, cols) in order, ``at_junction`` a bool per
    pixel (within 4 px of a junction, where lines meeting pull a centroid).

    At each junction the branches whose directions (over their last ``look`` pixels)
    continue each other within ``max_turn`` degrees are joined, best pairs first, where no
    other branch there continues either of them within ``ambiguity`` degrees as well; a
    branch joins at most one other at each end.
    """
    skeleton = _prune(skeleton, spur_length)
    degree = _degree(skeleton)
    runs = [run for run in (_walk(m) for m in _components(skeleton & (degree <= 2))) if len(run) >= 2]
    junctions, _ = ndimage.label(degree >= 3, structure=np.ones((3, 3)))
    reach = ndimage.grey_dilation(junctions, size=(5, 5))
    ends: dict[int, list[tuple[int, int, np.ndarray]]] = {}
    for r, run in enumerate(runs):
        for side in (0, 1):
            tip = run[0] if side == 0 else run[-1]
            inner = run[min(look, len(run) - 1)] if side == 0 else run[max(len(run) - 1 - look, 0)]
            where = int(reach[tip[0], tip[1]])
            if where:
                direction = (tip - inner).astype(np.float64)
                ends.setdefault(where, []).append((r, side, direction / max(np.linalg.norm(direction), 1e-9)))
    partner: dict[tuple[int, int], tuple[int, int]] = {}
    for group in ends.values():
        pairs = []
        for i, (ra, sa, da) in enumerate(group):
            for rb, sb, db in group[i + 1:]:
                if ra != rb:
                    pairs.append((float(np.degrees(np.arccos(np.clip(-da @ db, -1, 1)))), (ra, sa), (rb, sb)))
        for turn, a, b in sorted(pairs, key=lambda p: p[0]):
            # unambiguous only: where two lines merge at a shallow angle (a doubled line
            # touching itself) both continue the third, and joining either would jump lines
            rivals = [t for t, x, y in pairs if (x, y) != (a, b) and {a, b} & {x, y}]
            clear = all(t >= turn + ambiguity for t in rivals)
            if turn <= max_turn and clear and a not in partner and b not in partner:
                partner[a], partner[b] = b, a
    lines, used = [], set()
    order = sorted(range(len(runs)), key=lambda r: ((r, 0) in partner) and ((r, 1) in partner))
    for first in order:
        if first in used:
            continue
        # walk back to a free end, then forward from there
        r, side = first, 0
        seen = {first}
        while (r, side) in partner and partner[r, side][0] not in seen:
            r, side = partner[r, side]
            side = 1 - side
            seen.add(r)
        pieces, flags, current, entry = [], [], r, side
        while current not in used:
            used.add(current)
            run = runs[current] if entry == 0 else runs[current][::-1]
            near = np.zeros(len(run), dtype=bool)
            near[:4] = bool(pieces)
            if pieces:
                gap = _bridge(pieces[-1][-1], run[0])
                pieces.append(gap)
                flags.append(np.ones(len(gap), dtype=bool))
            pieces.append(run)
            flags.append(near)
            out = (current, 1 - entry)
            if out not in partner:
                break
            flags[-1][-4:] = True
            current, entry = partner[out]
        lines.append((np.concatenate(pieces), np.concatenate(flags)))
    return sorted(lines, key=lambda line: len(line[0]), reverse=True)


def _components(mask: np.ndarray) -> list[np.ndarray]:
    labels, n = ndimage.label(mask, structure=np.ones((3, 3)))
    return [labels == k for k in range(1, n + 1)]


def _bridge(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The pixels strictly between a and b on the straight run joining them."""
    steps = int(np.abs(b - a).max())
    if steps <= 1:
        return np.zeros((0, 2), dtype=a.dtype)
    t = np.linspace(0.0, 1.0, steps + 1)[1:-1, None]
    return np.rint(a + t * (b - a)).astype(a.dtype)


def _unit_normals(points: np.ndarray, sigma: float = 3.0) -> np.ndarray:
    smooth = ndimage.gaussian_filter1d(points, sigma, axis=0, mode="nearest")
    tangent = np.gradient(smooth, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    return np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)


def _profile(coverage: np.ndarray, points: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Coverage (N, S) sampled bilinearly at ``points + offset * normal`` (x, y image space)."""
    xy = points[:, None, :] + offsets[None, :, None] * normals[:, None, :]
    return ndimage.map_coordinates(coverage, [xy[..., 1] - 0.5, xy[..., 0] - 0.5], order=1, mode="constant")


def centre_across(coverage: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Each point moved along its normal to the coverage centroid of its own line's cross-section
    (the run of coverage > 0.05 round it, so a neighbouring line does not pull it)."""
    offsets = np.arange(-6.0, 6.01, 0.25)
    profile = _profile(coverage, points, normals, offsets)
    middle = len(offsets) // 2
    inked = profile > 0.05
    shifts = np.zeros(len(points))
    for i in range(len(points)):
        lo = hi = middle
        while lo > 0 and inked[i, lo - 1]:
            lo -= 1
        while hi < len(offsets) - 1 and inked[i, hi + 1]:
            hi += 1
        weights = profile[i, lo:hi + 1]
        if weights.sum() > 0:
            shifts[i] = float(weights @ offsets[lo:hi + 1] / weights.sum())
    return points + shifts[:, None] * normals


@dataclass(frozen=True)
class ReferenceLine:
    """One line of a drawing: its centreline and how crowded its surroundings are.

    Attributes
    ----------
    centre : (N, 2) sub-pixel centreline points (x, y), about 1 px apart, in order.
    normals : (N, 2) unit normals of the centreline.
    beside : (N, 2) distance (px) along the normal to the nearest other ink (coverage ≥ 0.5
        beyond the line's own cross-section) on the normal's side and on the other, ``inf``
        where none within 16 px.
    """

    centre: np.ndarray
    normals: np.ndarray
    beside: np.ndarray

    @property
    def neighbour(self) -> np.ndarray:
        """(N,) distance (px) across the line to the nearest other ink, either side."""
        return self.beside.min(axis=1)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.centre, axis=0), axis=1).sum())

    def share_with_neighbour(self, within: float) -> float:
        """The share of the line with other ink within ``within`` px across it."""
        return float(np.mean(self.neighbour <= within))


def _other_ink_beside(coverage: np.ndarray, centre: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(N, 2): per centreline point, the distance along the normal and against it to the
    nearest ink beyond the line's own cross-section (``inf`` where none within 16 px)."""
    offsets = np.arange(0.0, 16.01, 0.5)
    distance = np.full((len(centre), 2), np.inf)
    for side, sign in enumerate((1.0, -1.0)):
        profile = _profile(coverage, centre, sign * normals, offsets)
        for i, row in enumerate(profile):
            k = 0
            while k < len(row) and row[k] >= 0.5:  # the line's own ink
                k += 1
            while k < len(row) and row[k] < 0.5:  # paper
                k += 1
            if k < len(row):
                distance[i, side] = offsets[k]
    return distance


def reference_lines(coverage: np.ndarray, *, min_length: float = 60.0, trim: int = 5) -> list[ReferenceLine]:
    """The drawing's lines (followed straight through junctions) at least ``min_length`` px
    long, less ``trim`` px at each end. Each point is centred across its line, except near
    a junction, where the lines meeting there would pull the centroid; there the skeleton's
    own pixel stays."""
    lines = []
    for run, at_junction in through_lines(thin(coverage >= 0.5)):
        if len(run) < min_length + 2 * trim:
            break
        run, at_junction = run[trim:len(run) - trim], at_junction[trim:len(run) - trim]
        points = run[:, ::-1].astype(np.float64) + 0.5
        normals = _unit_normals(points)
        centre = np.where(at_junction[:, None], points, centre_across(coverage, points, normals))
        centre = ndimage.gaussian_filter1d(centre, 1.0, axis=0, mode="nearest")
        lines.append(ReferenceLine(centre, normals, _other_ink_beside(coverage, centre, normals)))
    return lines


def line_kind(line: ReferenceLine) -> str:
    """``single``: other ink within 12 px across the line along at most 10 % of it;
    ``doubled``: another line 3–10 px beside it along at least 60 % of it; else ``crowded``."""
    if line.share_with_neighbour(12.0) <= 0.1:
        return "single"
    if np.mean((line.neighbour >= 3.0) & (line.neighbour <= 10.0)) >= 0.6:
        return "doubled"
    return "crowded"


def all_centrelines(coverage: np.ndarray) -> cKDTree:
    """Every skeleton branch of the drawing, centred across, densified (for distance-to-ink)."""
    dense = []
    for run in branches(thin(coverage >= 0.5), spur_length=4):
        points = run[:, ::-1].astype(np.float64) + 0.5
        if len(points) >= 5:
            points = centre_across(coverage, points, _unit_normals(points, sigma=1.5))
        dense.append(densify(points))
    return cKDTree(np.concatenate(dense))


def densify(points: np.ndarray, step: float = 0.1) -> np.ndarray:
    """A polyline resampled at ``step`` px (for nearest-point distances to it)."""
    if len(points) < 2:
        return points
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    fine = np.arange(0.0, s[-1] + step / 2, step)
    return np.stack([np.interp(fine, s, points[:, 0]), np.interp(fine, s, points[:, 1])], axis=1)


def displaced_stroke(line: ReferenceLine, rng: np.random.Generator, *, spacing: float = 20.0,
                     lo: float = 5.0, hi: float = 8.0, margin: float = 12.0) -> tuple[np.ndarray, np.ndarray]:
    """A rough stroke over ``line``: points about ``spacing`` px apart along it, from
    ``margin`` px after its start to ``margin`` px before its end, each moved ``lo``–``hi``
    px across it to a random side (the artist's loose hand). Returns the stroke (M, 2) and
    per point the index of the centreline point it was made from."""
    seg = np.linalg.norm(np.diff(line.centre, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    span = max(s[-1] - 2 * margin, 1.0)
    count = max(2, int(round(span / spacing)) + 1)
    along = np.linspace(margin, margin + span, count).clip(0.0, s[-1])
    index = np.searchsorted(s, along).clip(0, len(s) - 1)
    offsets = rng.uniform(lo, hi, count) * rng.choice([-1.0, 1.0], count)
    return line.centre[index] + offsets[:, None] * line.normals[index], index


ON_LINE = 2.0  # px: a trace point this close to a centreline is on that line


@dataclass(frozen=True)
class LineFollowing:
    """How a trace follows, where it is doubled, the reference line its stroke was made from.

    Attributes
    ----------
    doubled : bool per trace point: the nearest other line lies 3-10 px beside its nearest
        reference point, which is 10 px or more inside the stroke's first and last points' own
        (at its ends a stroke point 8 px off may be nearer a line meeting this one).
    switched : on those points the trace has runs of 3 or more both on the reference
        (within 2 px of it) and on other ink (farther, but within 2 px of a centreline).
    consistency : of those points, the share on the line mostly followed (1 where none).
    switched_by_side, consistency_by_side : the same with the points taken apart by the side
        of the reference the nearest other line lies on: a reference that runs, where two
        lines merge, from the one line of a pair onto the other (the other line beside it on
        one side before, on the other after, as at the JoSTC cape's corners) does not make a
        trace that keeps to one line count as switching.
    """

    doubled: np.ndarray
    switched: bool
    consistency: float
    switched_by_side: bool
    consistency_by_side: float


def _runs(flags: np.ndarray, min_run: int = 3) -> int:
    """How many runs of at least ``min_run`` True values ``flags`` holds."""
    edges = np.diff(np.concatenate([[0], np.asarray(flags, dtype=np.int8), [0]]))
    return int(np.count_nonzero(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1) >= min_run))


def _switch(on_own: np.ndarray, on_other: np.ndarray) -> tuple[bool, float]:
    if not len(on_own):
        return False, 1.0
    return bool(_runs(on_own) and _runs(on_other)), float(max(on_own.mean(), on_other.mean()))


def line_following(line: ReferenceLine, chain: np.ndarray, d_ink: np.ndarray, made_from: np.ndarray,
                   *, step: float = 0.1) -> LineFollowing:
    """Score a trace ``chain`` (n, 2) of a stroke made from ``line`` (``made_from``: per
    stroke point the index of its centreline point), ``d_ink`` its points' distances to the
    nearest centreline of the drawing (:func:`all_centrelines`)."""
    d_own, nearest = cKDTree(densify(line.centre, step)).query(chain)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line.centre, axis=0), axis=1))])
    along = nearest * step
    beside = line.beside[np.searchsorted(arc, along).clip(0, len(arc) - 1)]
    interior = (along >= arc[made_from[0]] + 10.0) & (along <= arc[made_from[-1]] - 10.0)
    nearest_other = beside.min(axis=1)
    doubled = interior & (nearest_other >= 3.0) & (nearest_other <= 10.0)
    side = np.argmin(beside, axis=1)
    on_own, on_other = d_own <= ON_LINE, (d_own > ON_LINE) & (d_ink <= ON_LINE)
    switched, consistency = _switch(on_own[doubled], on_other[doubled])
    by_side = [_switch(on_own[doubled & (side == s)], on_other[doubled & (side == s)]) for s in (0, 1)]
    return LineFollowing(doubled, switched, consistency, any(sw for sw, _ in by_side), min(c for _, c in by_side))
