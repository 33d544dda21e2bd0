"""Visible silhouette and border detection on a uv-image (paper §4.1, CLASSIFY).

The uv-image is the model rendered without lighting or antialiasing with colour
``(u, v, id)`` per pixel (``celtex.nodes.uv_render`` makes it; this module does not care how).
Every boundary between two 4-neighbouring pixels is classified at once, vectorized:

1. the *closer* pixel ``p1``: the covered one if only one is covered, else the one of
   smaller depth ``Z`` (§4.1, steps 2–3);
2. a *discontinuity* when the colours differ: a different id, or ``u`` or ``v`` differing by
   more than ``tolerance`` (modulo 1 on a periodic direction, so the seam of a periodic
   parameter is no edge). Within one model a jump counts only where the two surface
   points ``P`` are also apart in 3-D (``gap_ratio``): where they are neighbours on the
   surface the jump is a singularity of the parameterization — a sphere's pole, where
   every u meets, or a texture seam — not a feature (the step beyond the farther pixel sets
   the scale, see ``_boundaries``);
3. a directed edge between the two pixel corners the pixels share, with ``p1`` on its left
   and ``p2`` on its right (step 5). *Left* is as seen on screen: walking along the edge, p1
   is on the walker's left hand. In image coordinates (x right, y down) an edge of direction
   ``d = (dx, dy)`` has its left side towards ``(dy, -dx)``; so a covered region is walked
   counter-clockwise on screen, which is a *negative* shoelace area in image coordinates;
4. its type: a border at u = 0, u = 1, v = 0 or v = 1, or a silhouette. Each border kind
   gets a confidence (below), the silhouette ``1 - max(border confidences)``, and the highest
   wins. A periodic direction has no borders.

Border confidence (the paper's "u at p1 very near 0 and u at p2 large"): how many pixels
p1's centre lies from the iso-line u = 0 (etc.), from p1's parameter and its gradient, and
how much that gradient crosses the boundary; the farther pixel must be background, another
model, or further from the extremum (see ``_border_confidence``). :func:`find_chains` then
chooses each edge's type from the confidences summed over a few edges along the contour,
so the handful of ambiguous edges round a corner of the parameter domain join a border
run instead of making chains of their own.

Chains are then the connected components of edges of one type and one id, linked head to
tail at pixel corners where the closer pixels' colours agree within ``link_tolerance`` or no
discontinuity parts them (a pole on the outline: u takes every value there along one
surface), and walked in order by depth-first search (scipy.sparse.csgraph). Where more than
two edges of one type and id meet at a corner (a pinch, or a junction of several runs) the
chains are split there: no edge is linked through that corner. An open chain inside a model
whose farther pixels are all one pixel from its outline (a strip one pixel thick at the
limb: a facet of a coarse mesh seen edge-on, the triangles past a pole) cannot be told from
the outline beside it; it is dropped and the outline linked through. All of it is linear in
the pixels.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.nodes.curves import BORDER_LABELS, MODEL_LABELS, Chain
from celtex.nodes.kinds import CHAINS, UV_IMAGE
from celtex.nodes.markers_layer import write_chain_layer
from celtex.nodes.node_io import BORDERS, PERIODIC_U, PERIODIC_V, read_passes

#: Default colour tolerance in parameter units. Within one smooth visible surface two
#: neighbouring pixels differ by the parameter gradient, e.g. ~0.001 per pixel across a
#: sphere of radius 150 px, growing to ~0.04 in the last pixel before its limb, where the
#: surface turns away; at a fold silhouette or a border lying over the same model the two
#: sides come from places far apart on the model. 0.05 (5 % of the texture) separates the two.
DEFAULT_TOLERANCE = 0.05
#: Default linking tolerance: consecutive closer pixels along one chain sit up to a pixel
#: apart across the steep direction of a limb, so they may differ by more than ``tolerance``.
DEFAULT_LINK_TOLERANCE = 0.25
#: A colour jump inside one model is a feature only where the 3-D gap between the two
#: surface points exceeds this many times the 3-D step to the next pixel on the farther
#: side (see ``_boundaries``).
DEFAULT_GAP_RATIO = 3.0

#: Edges either side of an edge whose confidences choose its type (see ``_smoothed_types``).
TYPE_WINDOW = 2
_N_TYPES = len(MODEL_LABELS)


class UvImageError(ValueError):
    """The uv-image is malformed: missing passes, mismatched shapes, bad ids."""


def _check_uv_image(uv_image: dict) -> tuple[int, int]:
    missing = [k for k in ("u", "v", "id", "Z", "P") if k not in uv_image]
    if missing:
        raise UvImageError(f"uv-image lacks the pass(es) {missing}; it needs u, v, id, Z and P")
    u = np.asarray(uv_image["u"])
    if u.ndim != 2:
        raise UvImageError(f"pass 'u' must be a 2-D (rows, cols) array, got shape {u.shape}")
    shape = u.shape
    for key in ("v", "id", "Z"):
        if np.asarray(uv_image[key]).shape != shape:
            raise UvImageError(f"pass {key!r} has shape {np.asarray(uv_image[key]).shape}, 'u' has {shape}")
    if np.asarray(uv_image["P"]).shape != (*shape, 3):
        raise UvImageError(f"pass 'P' must have shape {(*shape, 3)}, got {np.asarray(uv_image['P']).shape}")
    ids = np.asarray(uv_image["id"])
    if not np.all(np.isfinite(ids)) or np.any(ids < 0) or np.any(ids != np.round(ids)):
        raise UvImageError("pass 'id' must hold whole numbers >= 0 (0 = background)")
    return shape


def _param_distance(a: np.ndarray, b: np.ndarray, periodic: bool) -> np.ndarray:
    d = np.abs(a - b)
    if periodic:
        d = np.mod(d, 1.0)
        d = np.minimum(d, 1.0 - d)
    return d


def _periodic_lerp(a: np.ndarray, b: np.ndarray, weight: np.ndarray, periodic: bool) -> np.ndarray:
    """``a + weight * (b - a)`` for parameter values; the shorter way round (into [0, 1)) when periodic."""
    d = b - a
    if not periodic:
        return a + weight * d
    return np.mod(a + weight * (d - np.round(d)), 1.0)


def _beyond(pixel: np.ndarray, other: np.ndarray, H: int, W: int) -> tuple[np.ndarray, np.ndarray]:
    """The pixel on the far side of ``pixel`` from its neighbour ``other`` (flat indices), and whether it exists."""
    r, c = np.divmod(pixel, W)
    ro, co = np.divmod(other, W)
    rb, cb = 2 * r - ro, 2 * c - co
    inside = (rb >= 0) & (rb < H) & (cb >= 0) & (cb < W)
    return np.where(inside, rb * W + cb, pixel), inside


def _boundaries(cov, ids, u, v, Z, P, tolerance, periodic, gap_ratio):
    """Flat pixel indices (a, b) of every discontinuous 4-neighbour boundary, and its axis (0: a|b, 1: a/b).

    A colour jump between two pixels of one model counts only where their surface points are
    also apart in 3-D: more than ``gap_ratio`` times the 3-D step from the farther pixel to
    the next one beyond it (from the closer pixel to the one beyond it where the farther
    pixel has none on its model). Where the points are neighbours on the surface, the jump is
    a singularity or seam of the parameterization (the pole of a sphere, where every u
    meets; a texture seam), not a silhouette or border. The farther side sets the scale
    because that is where a limb turns away: past a pole near the outline, or on a facet of a
    coarse mesh seen edge-on, one pixel there spans as much of the surface as the jump; a
    fold's far surface, seen face on, does not.
    """
    H, W = cov.shape
    idx = np.arange(H * W).reshape(H, W)
    a_parts, b_parts, ax_parts, same_parts = [], [], [], []
    for axis, (sa, sb) in enumerate((
        ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),  # left | right
        ((slice(None, -1), slice(None)), (slice(1, None), slice(None))),  # top / bottom
    )):
        ca, cb = cov[sa], cov[sb]
        same = ca & cb & (ids[sa] == ids[sb])
        jump = (_param_distance(u[sa], u[sb], periodic[0]) > tolerance) | (
            _param_distance(v[sa], v[sb], periodic[1]) > tolerance)
        disc = (ca != cb) | (ca & cb & ~same) | (same & jump)
        a_parts.append(idx[sa][disc])
        b_parts.append(idx[sb][disc])
        ax_parts.append(np.full(int(disc.sum()), axis, dtype=np.int8))
        same_parts.append(same[disc])
    a, b, ax, same = (np.concatenate(parts) for parts in (a_parts, b_parts, ax_parts, same_parts))

    Pf, covf, idf = P.reshape(-1, 3), cov.reshape(-1), ids.reshape(-1)
    check = np.nonzero(same)[0]
    pa, pb = a[check], b[check]
    gap = np.linalg.norm(Pf[pa] - Pf[pb], axis=1)
    steps = []
    for near, other in ((pa, pb), (pb, pa)):
        beyond, ok = _beyond(near, other, H, W)
        ok &= covf[beyond] & (idf[beyond] == idf[near])
        steps.append(np.where(ok, np.linalg.norm(Pf[near] - Pf[beyond], axis=1), np.inf))
    Zf = Z.reshape(-1)
    a_farther = Zf[pa] > Zf[pb]
    far_step, near_step = np.where(a_farther, steps[0], steps[1]), np.where(a_farther, steps[1], steps[0])
    step = np.where(np.isfinite(far_step), far_step, near_step)
    keep = np.ones(len(a), dtype=bool)
    keep[check] = ~(gap <= gap_ratio * step)
    return a[keep], b[keep], ax[keep]


def _gradient(values, p1, neighbours, ok) -> np.ndarray:
    """Per-pixel gradient (E, 2) = (d/dcol, d/drow) of ``values`` at pixels ``p1``.

    ``neighbours`` / ``ok`` hold the left, right, up and down neighbours and whether each is
    on the same smooth surface; central differences where both sides are, one-sided where
    one is, NaN where none is.
    """
    grads = []
    for lo, hi in ((0, 1), (2, 3)):
        has_lo, has_hi = ok[lo], ok[hi]
        x1 = values[p1]
        d_lo = np.where(has_lo, x1 - values[neighbours[lo]], 0.0)
        d_hi = np.where(has_hi, values[neighbours[hi]] - x1, 0.0)
        count = has_lo.astype(float) + has_hi
        with np.errstate(invalid="ignore", divide="ignore"):
            grads.append(np.where(count > 0, (d_lo + d_hi) / count, np.nan))
    return np.stack(grads, axis=1)


def _border_confidence(p1, p2, same_surface, values_uv, covered2_same, tolerance, periodic, borders, shape):
    """Confidence (E, 4) of each border kind u0, u1, v0, v1 for edges with closer pixel p1.

    A border of kind k is the iso-line x = extremum of the parameter x (u or v). Its image
    distance from p1's centre is ``dist = |x1 - extremum| / |grad x|`` pixels (the gradient
    from p1's neighbours on the same surface); a border passes between p1's and p2's
    centres, so ``near = clip(2 - dist, 0, 1)``. To tell the two borders of a corner pixel
    apart, the confidence is weighted by how much the gradient crosses the boundary,
    ``0.6 + 0.4 |grad x . n| / |grad x|`` (n: the unit step from p1 to p2), which keeps the
    risers of a slanted border's staircase (crossed sideways) above the silhouette's
    ``1 - max``. The farther pixel must be background, another model, or at least
    ``tolerance`` further from the extremum than p1. Without usable neighbours the gradient
    is taken as ``tolerance`` per pixel.
    """
    H, W = shape
    r1, c1 = np.divmod(p1, W)
    r2, c2 = np.divmod(p2, W)
    normal = np.stack([c2 - c1, r2 - r1], axis=1).astype(np.float64)
    neighbours, ok = [], []
    for dr, dc in ((0, -1), (0, 1), (-1, 0), (1, 0)):
        rn, cn = r1 + dr, c1 + dc
        inside = (rn >= 0) & (rn < H) & (cn >= 0) & (cn < W)
        index = np.where(inside, rn * W + cn, p1)
        neighbours.append(index)
        ok.append(inside & same_surface(p1, index))
    conf = np.zeros((len(p1), 4))
    for axis, values in enumerate(values_uv):
        if periodic[axis]:
            continue
        grad = _gradient(values, p1, neighbours, ok)
        magnitude = np.hypot(grad[:, 0], grad[:, 1])
        usable = np.isfinite(magnitude) & (magnitude > 0)
        magnitude = np.where(usable, magnitude, tolerance)
        crossing = np.where(usable, np.abs(np.einsum("ij,ij->i", np.nan_to_num(grad), normal)) / magnitude, 1.0)
        x1, x2 = values[p1], values[p2]
        for side, extremum in enumerate((0.0, 1.0)):
            if BORDER_LABELS[2 * axis + side] not in borders:
                continue
            d1 = np.abs(x1 - extremum)
            near = np.clip(2.0 - d1 / magnitude, 0.0, 1.0)
            far = np.where(covered2_same, np.clip((np.abs(x2 - extremum) - d1) / tolerance, 0.0, 1.0), 1.0)
            conf[:, 2 * axis + side] = near * far * (0.6 + 0.4 * crossing)
    return conf


def classify(
    uv_image: dict,
    *,
    periodic: tuple[bool, bool] = (False, False),
    tolerance: float = DEFAULT_TOLERANCE,
    gap_ratio: float = DEFAULT_GAP_RATIO,
    borders: tuple[str, ...] = BORDER_LABELS,
) -> dict[str, np.ndarray]:
    """CLASSIFY (§4.1): the directed, typed edges of the discontinuity graph of a uv-image.

    Returns arrays, one entry per edge: ``tail``, ``head`` (flat corner indices
    ``y * (W + 1) + x``), ``p1``, ``p2`` (flat pixel indices ``row * W + col`` of the closer
    and farther pixel), ``type`` (index into :data:`celtex.nodes.curves.MODEL_LABELS`, the
    highest of this edge's own confidences) and ``confidence`` (E, 5) in that label order.
    """
    if not tolerance > 0:
        raise ValueError(f"tolerance must be positive, got {tolerance}")
    unknown = set(borders) - set(BORDER_LABELS)
    if unknown:
        raise ValueError(f"unknown border kinds {sorted(unknown)}; they are {BORDER_LABELS}")
    H, W = _check_uv_image(uv_image)
    u = np.asarray(uv_image["u"], dtype=np.float64)
    v = np.asarray(uv_image["v"], dtype=np.float64)
    ids = np.asarray(uv_image["id"]).astype(np.int64)
    Z = np.asarray(uv_image["Z"], dtype=np.float64)
    P = np.asarray(uv_image["P"], dtype=np.float64)
    cov = ids > 0
    if np.any(cov & ~(np.isfinite(u) & np.isfinite(v) & np.isfinite(Z) & np.all(np.isfinite(P), axis=-1))):
        raise UvImageError("covered pixels (id > 0) must have finite u, v, Z and P")
    a, b, axis = _boundaries(cov, ids, u, v, Z, P, tolerance, periodic, gap_ratio)

    covf, Zf, idf, uf, vf = cov.reshape(-1), Z.reshape(-1), ids.reshape(-1), u.reshape(-1), v.reshape(-1)
    a_closer = covf[a] & (~covf[b] | (Zf[a] <= Zf[b]))
    p1 = np.where(a_closer, a, b)
    p2 = np.where(a_closer, b, a)

    # corners shared by a and b: a boundary right of pixel (r, c) runs (c+1, r)-(c+1, r+1);
    # one below it runs (c, r+1)-(c+1, r+1). Direction puts p1 on the left (see module doc).
    r, c = np.divmod(a, W)
    W1 = W + 1
    vert = axis == 0
    start = np.where(vert, r * W1 + c + 1, (r + 1) * W1 + c)
    end = np.where(vert, (r + 1) * W1 + c + 1, (r + 1) * W1 + c + 1)
    # a closer on the left of a vertical boundary walks up; a closer above a horizontal one walks right
    forward = np.where(vert, ~a_closer, a_closer)
    tail = np.where(forward, start, end)
    head = np.where(forward, end, start)

    def same_surface(a_pix, b_pix):
        return (idf[a_pix] == idf[b_pix]) & covf[b_pix] & (
            _param_distance(uf[a_pix], uf[b_pix], periodic[0]) <= tolerance) & (
            _param_distance(vf[a_pix], vf[b_pix], periodic[1]) <= tolerance)

    covered2_same = covf[p2] & (idf[p2] == idf[p1])
    border = _border_confidence(p1, p2, same_surface, (uf, vf), covered2_same, tolerance, periodic, borders, (H, W))
    confidence = np.concatenate([1.0 - border.max(axis=1, initial=0.0)[:, None], border], axis=1)
    return {
        "tail": tail, "head": head, "p1": p1, "p2": p2,
        "type": np.argmax(confidence, axis=1), "confidence": confidence,
    }


def _one_surface(a: np.ndarray, b: np.ndarray, edges, covf, idf, W: int) -> np.ndarray:
    """Whether pixels ``a`` and ``b`` (the same, 4- or 8-neighbours: two closer pixels at one
    corner) lie on one surface with no discontinuity between them: no edge separates them,
    or, diagonally, them and one of the two pixels they both touch."""
    n = covf.size
    lo, hi = np.minimum(edges["p1"], edges["p2"]), np.maximum(edges["p1"], edges["p2"])
    cut = np.sort(lo * n + hi)

    def joined(x, y):
        key = np.minimum(x, y) * n + np.maximum(x, y)
        pos = np.minimum(np.searchsorted(cut, key), len(cut) - 1)
        return covf[x] & covf[y] & (idf[x] == idf[y]) & (cut[pos] != key)

    ra, ca = np.divmod(a, W)
    rb, cb = np.divmod(b, W)
    result = (a == b) | ((np.abs(ra - rb) + np.abs(ca - cb) == 1) & joined(a, b))
    diagonal = (ra != rb) & (ca != cb)
    for via in (ra * W + cb, rb * W + ca):
        result |= diagonal & joined(a, via) & joined(via, b)
    return result


def _successors(edges, cls, uf, vf, link_tolerance, periodic, same_surface) -> np.ndarray:
    """For each edge the next edge of its class (or -1): one in and one out of the class at
    the corner, their closer pixels alike in colour or ``same_surface`` (a pole on the
    outline, where u takes every value at one point)."""
    n = len(edges["tail"])
    n_cls = int(cls.max()) + 1 if n else 1
    out_key = edges["tail"] * n_cls + cls
    in_key = edges["head"] * n_cls + cls
    order = np.argsort(out_key, kind="stable")
    sorted_out = out_key[order]
    keys, counts_out = np.unique(sorted_out, return_counts=True)
    in_keys, counts_in = np.unique(in_key, return_counts=True)
    pos = np.searchsorted(keys, in_key)
    pos = np.minimum(pos, len(keys) - 1)
    has_out = keys[pos] == in_key
    n_out = np.where(has_out, counts_out[pos], 0)
    n_in = counts_in[np.searchsorted(in_keys, in_key)]
    ok = has_out & (n_out == 1) & (n_in == 1)
    succ = np.full(n, -1, dtype=np.int64)
    cand = order[np.searchsorted(sorted_out, in_key[ok])]
    src = np.nonzero(ok)[0]
    p_src, p_dst = edges["p1"][src], edges["p1"][cand]
    agree = (_param_distance(uf[p_src], uf[p_dst], periodic[0]) <= link_tolerance) & (
        _param_distance(vf[p_src], vf[p_dst], periodic[1]) <= link_tolerance)
    agree |= same_surface(p_src, p_dst)
    succ[src[agree]] = cand[agree]
    return succ


def _smoothed_types(confidence: np.ndarray, contour: np.ndarray) -> np.ndarray:
    """Edge types from confidences summed over a window of edges along the contour.

    ``contour`` links each edge to the next one of the same model whatever its type. A
    pixel at a corner of the parameter domain is near two extrema at once, and the few
    edges round it would otherwise flip between the two border kinds and make chains of
    their own; summed over ``2 * TYPE_WINDOW + 1`` edges they join the run beside them.
    """
    n = len(contour)
    pred = np.full(n, -1, dtype=np.int64)
    has = contour >= 0
    pred[contour[has]] = np.nonzero(has)[0]
    padded = np.vstack([confidence, np.zeros((1, confidence.shape[1]))])  # index -1: no neighbour
    total = confidence.copy()
    for step in (contour, pred):
        current = np.arange(n)
        for _ in range(TYPE_WINDOW):
            current = np.where(current >= 0, step[np.maximum(current, 0)], -1)
            total += padded[current]
    return np.argmax(total, axis=1)


def _walk(succ: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Order the edges chain by chain; return (edge order, chain label per ordered edge, closed per chain).

    Each edge has at most one successor and one predecessor, so the components are simple
    paths and cycles. A super-root is linked to the first edge of every path and to the
    smallest edge of every cycle (whose link into it is cut); one depth-first search from the
    root then lists every chain contiguously and in walking order.
    """
    n = len(succ)
    has_pred = np.zeros(n, dtype=bool)
    has_pred[succ[succ >= 0]] = True
    src = np.nonzero(succ >= 0)[0]
    graph = sp.csr_array((np.ones(len(src)), (src, succ[src])), shape=(n, n))
    n_comp, comp = csgraph.connected_components(graph, directed=True, connection="weak")
    starts_path = np.nonzero(~has_pred)[0]
    path_comps = np.zeros(n_comp, dtype=bool)
    path_comps[comp[starts_path]] = True
    first = np.full(n_comp, n, dtype=np.int64)
    np.minimum.at(first, comp, np.arange(n))
    cycle_starts = first[~path_comps]
    # cut each cycle's link into its start edge
    cut = np.isin(succ, cycle_starts) & ~path_comps[comp]
    keep = (succ >= 0) & ~cut
    starts = np.concatenate([starts_path, cycle_starts])
    root = n
    rows = np.concatenate([np.nonzero(keep)[0], np.full(len(starts), root)])
    cols = np.concatenate([succ[keep], starts])
    tree = sp.csr_array((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1))
    order = csgraph.depth_first_order(tree, root, directed=True, return_predecessors=False)[1:]
    return order, comp[order], ~path_comps


def _link(edges, idf, uf, vf, link_tolerance, periodic, W):
    """Type the edges (smoothed along the contour) and link them into chains.

    Sets ``edges["type"]``; returns the runs of edge indices, one per chain in walking order
    and ordered by their first edge, each with its component labels, and ``closed`` per
    component (see :func:`_walk`)."""
    model = idf[edges["p1"]]
    covf = idf > 0

    def same_surface(a, b):
        return _one_surface(a, b, edges, covf, idf, W)

    contour = _successors(edges, model, uf, vf, link_tolerance, periodic, same_surface)
    edges["type"] = _smoothed_types(edges["confidence"], contour)
    succ = _successors(edges, edges["type"].astype(np.int64) + _N_TYPES * model, uf, vf, link_tolerance, periodic,
                       same_surface)
    order, label, closed = _walk(succ)
    bounds = np.nonzero(np.diff(label))[0] + 1
    runs = sorted(zip(np.split(order, bounds), np.split(label, bounds)), key=lambda rc: int(rc[0][0]))
    return runs, closed


def _on_outline_sliver(p1, p2, covf, idf, H, W) -> np.ndarray:
    """Whether each edge lies inside its model with the farther pixel one pixel from the
    outline: p2 is the model's, and the pixel beyond it (from p1) is not (nor the image's edge)."""
    beyond, inside = _beyond(p2, p1, H, W)
    own = covf[p2] & (idf[p2] == idf[p1])
    return own & inside & ~(covf[beyond] & (idf[beyond] == idf[p1]))


def find_chains(
    uv_image: dict,
    *,
    periodic: tuple[bool, bool] = (False, False),
    tolerance: float = DEFAULT_TOLERANCE,
    link_tolerance: float = DEFAULT_LINK_TOLERANCE,
    gap_ratio: float = DEFAULT_GAP_RATIO,
    borders: tuple[str, ...] = BORDER_LABELS,
) -> list[Chain]:
    """Visible silhouette and border chains of a uv-image (§4.1).

    Parameters
    ----------
    uv_image : dict of float32 arrays indexed [row, col]: ``u``, ``v``, ``id`` (0 =
        background), ``Z`` (camera depth, +inf on background) and ``P`` (H, W, 3, the
        world point seen at each pixel centre).
    periodic : whether u and v are periodic: a periodic direction gives no border and no
        seam edge, and is compared modulo 1.
    tolerance : colour tolerance for a discontinuity (see :data:`DEFAULT_TOLERANCE`).
    link_tolerance : colour tolerance for linking consecutive edges into one chain.
    gap_ratio : see :data:`DEFAULT_GAP_RATIO`.
    borders : the border kinds the model has. A sphere's v = 0 and v = 1 are its poles,
        points rather than borders, so a sphere passes ``()``; a periodic direction has no
        borders whatever this says.

    Returns
    -------
    list of :class:`~celtex.nodes.curves.Chain`, ordered by their first edge (deterministic).
    A closed chain lists each corner once; an open one ends at its last edge's head corner.
    Each point carries the mean ``st`` and ``P`` of the closer pixels of the edges entering
    and leaving it (the pixel centres either side of the corner along the chain); the end
    points of an open chain extrapolate half a pixel from their edge's pixel and the next.
    """
    if not link_tolerance > 0:
        raise ValueError(f"link_tolerance must be positive, got {link_tolerance}")
    edges = classify(uv_image, periodic=periodic, tolerance=tolerance, gap_ratio=gap_ratio, borders=borders)
    if len(edges["tail"]) == 0:
        return []
    H, W = np.asarray(uv_image["u"]).shape
    uf = np.asarray(uv_image["u"], dtype=np.float64).reshape(-1)
    vf = np.asarray(uv_image["v"], dtype=np.float64).reshape(-1)
    idf = np.asarray(uv_image["id"]).astype(np.int64).reshape(-1)
    Pf = np.asarray(uv_image["P"], dtype=np.float64).reshape(-1, 3)
    covf = idf > 0
    runs, closed = _link(edges, idf, uf, vf, link_tolerance, periodic, W)
    thin = _on_outline_sliver(edges["p1"], edges["p2"], covf, idf, H, W)
    drop = [run for run, comps in runs if not closed[comps[0]] and np.all(thin[run])]
    if drop:
        keep = np.ones(len(thin), dtype=bool)
        keep[np.concatenate(drop)] = False
        edges = {name: values[keep] for name, values in edges.items()}
        runs, closed = _link(edges, idf, uf, vf, link_tolerance, periodic, W)
    W1 = W + 1
    chains = []
    for run, comps in runs:
        is_closed = bool(closed[comps[0]])
        corners = edges["tail"][run]
        pixels = edges["p1"][run]
        if is_closed:
            before, after, weight = np.roll(pixels, 1), pixels, np.full(len(pixels), 0.5)
        else:
            corners = np.append(corners, edges["head"][run[-1]])
            before, after = np.append(pixels[:1], pixels), np.append(pixels, pixels[-1:])
            weight = np.full(len(corners), 0.5)
            if len(pixels) > 1:
                # an end corner lies half a pixel before its edge's closer-pixel centre:
                # extrapolate back to it from the next edge's (a - (b - a) / 2) where the
                # two edges run straight on (at a turn they share the pixel, or cut a corner)
                step = edges["head"][run] - edges["tail"][run]
                before[0], after[0], before[-1], after[-1] = pixels[0], pixels[1], pixels[-1], pixels[-2]
                weight[0] = -0.5 if step[0] == step[1] else 0.0
                weight[-1] = -0.5 if step[-1] == step[-2] else 0.0
        y, x = np.divmod(corners, W1)
        chains.append(Chain(
            label=MODEL_LABELS[int(edges["type"][run[0]])], closed=is_closed,
            xy=np.stack([x, y], axis=1).astype(np.float64),
            st=np.stack([_periodic_lerp(uf[before], uf[after], weight, periodic[0]),
                         _periodic_lerp(vf[before], vf[after], weight, periodic[1])], axis=1),
            P=Pf[before] + weight[:, None] * (Pf[after] - Pf[before]),
            texture_id=int(idf[pixels[0]]),
        ))
    return stitch_chains(chains)


def stitch_chains(chains: list[Chain], *, spur_edges: int = 2) -> list[Chain]:
    """Join open chains of one label and texture id where one ends on the corner the next
    starts from, and close a chain that ends where it starts — where that corner is no
    junction (exactly one chain ends and one starts there; a pinch stays split).

    Linking by colour breaks a chain where (u, v) jumps along it although the outline goes
    on — at a sphere's pole on its silhouette, u takes every value at one point — and where
    the outline grazes a uv seam it leaves spurs of one or two pixel boundaries. Spurs of at
    most ``spur_edges`` edges are dropped first; then the corners are shared, so the outline
    is one curve (§4.1: chains are the connected components).
    """
    chains = [c for c in chains if c.closed or len(c.xy) > spur_edges + 1]
    while True:
        ends = Counter(tuple(c.xy[-1]) for c in chains if not c.closed)
        starts = Counter(tuple(c.xy[0]) for c in chains if not c.closed)
        joinable = {k for k in ends if ends[k] == 1 and starts.get(k) == 1}
        join = next(((i, j) for i, a in enumerate(chains) if not a.closed and tuple(a.xy[-1]) in joinable
                     for j, b in enumerate(chains) if not b.closed and tuple(b.xy[0]) == tuple(a.xy[-1])
                     and b.label == a.label and b.texture_id == a.texture_id), None)
        if join is None:
            return chains
        i, j = join
        a, b = chains[i], chains[j]
        if i == j:
            chains[i] = Chain(a.label, True, a.xy[:-1], a.st[:-1], a.P[:-1], a.texture_id)
        else:
            chains[i] = Chain(a.label, False, np.concatenate([a.xy, b.xy[1:]]), np.concatenate([a.st, b.st[1:]]),
                              np.concatenate([a.P, b.P[1:]]), a.texture_id)
            del chains[j]


class SilhouetteNode(NodeType):
    """CLASSIFY over the uv-image and the chains of its connected components (§4.1)."""

    name = "silhouette"
    version = 3  # 2: chains stitched at shared corners, seam spurs dropped; 3: poles, edge-on facets
    doc = "Find the visible silhouette and border chains of a uv-image (§4.1, CLASSIFY)."
    inputs = (Input("uv", UV_IMAGE, "the uv-image from uv_render"),)
    params = (
        Param("tolerance", "float", DEFAULT_TOLERANCE, "colour difference (u, v) that makes a discontinuity", range=(1e-6, 1.0)),
        Param("link_tolerance", "float", DEFAULT_LINK_TOLERANCE, "colour difference allowed between linked edges of one chain", range=(1e-6, 1.0)),
    )
    outputs = (Output("chains", CHAINS, "linear BasisCurves under /Chains (schemas/files/markers.md)"),)

    def compute(self, ctx) -> None:
        (path,) = ctx.inputs["uv"]
        passes, attributes = read_passes(path, ("u", "v", "id", "Z", "P"))
        periodic = (bool(attributes.get(PERIODIC_U, 0)), bool(attributes.get(PERIODIC_V, 0)))
        borders = tuple(b for b in str(attributes.get(BORDERS, "")).split(",") if b)
        chains = find_chains(passes, periodic=periodic, borders=borders, tolerance=ctx.params["tolerance"],
                             link_tolerance=ctx.params["link_tolerance"])
        write_chain_layer(ctx.output("chains"), chains, periodic)


