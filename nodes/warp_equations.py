"""The warp's equations: the depth-preserving warp of the model's projection onto the drawing
(paper §5, §6.1–6.4), as plain functions over numpy arrays (no USD).

Every marker pair i gives, at each uniform sample t_k of its curves, two coordinate systems:
one on the model marker M_i (origin M_i(t), abscissa its tangent, ordinate perpendicular) and
one on the drawing marker D_i. A screen point p has coordinates (x, y) in the model system and
the tentative drawing point q_i(t) = D_i(t) + x x̂_d + y ŷ_d (eq. 1). The warped point is the
weighted average (eq. 4)::

    q = sum_i w_i ∫ c_i(t) q_i(t) dt  /  sum_i w_i ∫ c_i(t) dt,   c_i(t) = 1 / (ε + d_i(t)^f)  (3)

where d_i(t) is the distance between the 3-D point under p and the 3-D point under M_i(t) on
the undeformed reference mesh — world-space or along the surface (§5.1) — measured relative
to a reference length (the model's bounding-box diagonal), so that ε and f mean the same
whatever the scene's units. ``distance="screen"`` is the traditional 2-D variant the paper
contrasts its warp with (Figure 6), kept for comparison.

The integrals are the trapezoid rule on the uniform samples (periodic for closed curves,
§5.3). Marker points (§6.3) are single coordinate systems that enter the same sums with
quadrature weight w_i. §6.4's ordinate direction adjustment replaces each drawing ordinate
ŷ_d by ŷ'_d before eq. (1), computed once per sample (:func:`adjust_ordinates`).

Depth is kept by :func:`warp_mesh_points`: it projects the vertices, warps their screen points
and unprojects them at their original camera depth (§5).

The pairs come from :mod:`celtex.nodes.warp_pairs` (sampled and oriented from the markers
layer), the second stage that makes the warp exact at the markers from
:mod:`celtex.nodes.warp_exact`; the node that reads and writes the files is
:mod:`celtex.nodes.warp`.

Image space follows DESIGN.md: pixels, origin top-left, x right, y down.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial
from typing import Literal, Sequence

import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial.distance import cdist

from . import surface_distance
from .camera import Camera
from .surface_distance import SurfaceDistances
from .warp_exact import exact_correction

Distance = Literal["world", "surface", "screen"]
Method = Literal["fast", "reference"]

#: Vertex-sample products per chunk: bounds the warp's working memory (about 12 bytes each on
#: the fast path, about 100 on the reference path) whatever the vertex count.
CHUNK_ELEMENTS = 1 << 20


def _as_array(name: str, what: str, value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as float64 of exactly ``shape``, all finite, or a ValueError naming the marker."""
    array = np.asarray(value, dtype=np.float64)
    if array.shape != shape:
        raise ValueError(f"marker {name!r}: {what} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"marker {name!r}: {what} contains NaN or infinite values")
    return array


def _unit(name: str, what: str, vectors: np.ndarray) -> np.ndarray:
    """Rows of ``vectors`` normalised; a zero row is a ValueError naming the marker."""
    norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
    if np.any(norm <= 0.0):
        raise ValueError(f"marker {name!r}: {what} has a zero-length vector")
    return vectors / norm


def _perpendicular(v: np.ndarray) -> np.ndarray:
    """The ordinate of an abscissa: ``v`` turned a quarter turn, (x, y) -> (-y, x)."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


@dataclass(frozen=True)
class MarkerPairSamples:
    """One marker pair i sampled uniformly in t (paper §5.1, §5.3).

    All arrays have one row per sample t_k, k = 0 .. S-1: t_k = k / (S - 1) for an open pair,
    t_k = k / S for a closed one (the sample at t = 1 would repeat t = 0).

    Attributes
    ----------
    name : str
        The pair's name, for error messages.
    model_xy, model_tangent : (S, 2)
        M_i(t) in image-space pixels and its tangent (any length; normalised where used).
    model_P : (S, 3)
        The 3-D point under M_i(t) on the undeformed reference mesh (world space).
    model_st, model_st_tangent : (S, 2)
        Its parameter-space point and the marker's direction in parameter space (§6.4's
        ŷ_p is taken perpendicular to it). A zero st tangent leaves that sample out of §6.4.
    drawing_xy, drawing_tangent : (S, 2)
        D_i(t) and its tangent in image space.
    weight : float
        The user's weight w_i > 0 of eq. (4).
    closed : bool
        Whether both curves are closed (periodic in t).
    """

    name: str
    model_xy: np.ndarray
    model_tangent: np.ndarray
    model_P: np.ndarray
    model_st: np.ndarray
    model_st_tangent: np.ndarray
    drawing_xy: np.ndarray
    drawing_tangent: np.ndarray
    weight: float = 1.0
    closed: bool = False

    def __post_init__(self) -> None:
        name = self.name
        n = np.shape(self.drawing_xy)[0] if np.ndim(self.drawing_xy) == 2 else 0
        if n < 2:
            raise ValueError(f"marker {name!r}: the drawing marker has {n} sample(s); a marker needs at least two")
        for field, cols in [("model_xy", 2), ("model_tangent", 2), ("model_P", 3), ("model_st", 2),
                            ("model_st_tangent", 2), ("drawing_xy", 2), ("drawing_tangent", 2)]:
            object.__setattr__(self, field, _as_array(name, field, getattr(self, field), (n, cols)))
        if not (np.isfinite(self.weight) and self.weight > 0.0):
            raise ValueError(f"marker {name!r}: weight must be a positive number, got {self.weight}")
        for curve in ("model", "drawing"):
            xy = getattr(self, f"{curve}_xy")
            if np.ptp(xy, axis=0).max() <= 0.0:
                raise ValueError(f"marker {name!r}: the {curve} marker has zero length (all samples coincide)")
            _unit(name, f"{curve}_tangent", getattr(self, f"{curve}_tangent"))

    @property
    def quadrature(self) -> np.ndarray:
        """(S,) trapezoid weights of ∫_0^1 dt on the samples (periodic for a closed pair)."""
        n = len(self.model_xy)
        if self.closed:
            return np.full(n, 1.0 / n)
        weights = np.full(n, 1.0 / (n - 1))
        weights[[0, -1]] *= 0.5
        return weights


@dataclass(frozen=True)
class MarkerPointSamples:
    """A marker point (§6.3): one coordinate system, embedded in the image plane.

    It adds to the sums of eq. (4) like one curve sample with quadrature weight ``weight``.
    Its abscissa directions default to the image x axis (a pure translation); it takes no
    part in §6.4's adjustment, having no direction in parameter space.
    """

    name: str
    model_xy: np.ndarray
    model_P: np.ndarray
    drawing_xy: np.ndarray
    weight: float = 1.0
    model_direction: np.ndarray = (1.0, 0.0)
    drawing_direction: np.ndarray = (1.0, 0.0)

    def __post_init__(self) -> None:
        for field, cols in [("model_xy", 2), ("model_P", 3), ("drawing_xy", 2),
                            ("model_direction", 2), ("drawing_direction", 2)]:
            object.__setattr__(self, field, _as_array(self.name, field, getattr(self, field), (cols,)))
        if not (np.isfinite(self.weight) and self.weight > 0.0):
            raise ValueError(f"marker {self.name!r}: weight must be a positive number, got {self.weight}")
        _unit(self.name, "model_direction", self.model_direction)
        _unit(self.name, "drawing_direction", self.drawing_direction)


Marker = MarkerPairSamples | MarkerPointSamples


@dataclass(frozen=True)
class CoordinateSystems:
    """The K coordinate-system pairs of all markers, concatenated in marker order (§5.3).

    Row k is one sample t of one marker: model origin ``model_xy`` with orthonormal axes
    ``model_x``, ``model_y``; drawing origin ``drawing_xy`` with abscissa ``drawing_x`` and
    ordinate ``drawing_y`` (perpendicular, or §6.4-adjusted); ``model_P`` its 3-D point,
    ``st_y`` the parameter-space ordinate ŷ_p (zero where undefined: marker points), and
    ``quadrature`` w_i times the sample's share of ∫ dt, so eq. (4)'s sums are sums over k.
    """

    model_xy: np.ndarray
    model_x: np.ndarray
    model_y: np.ndarray
    drawing_xy: np.ndarray
    drawing_x: np.ndarray
    drawing_y: np.ndarray
    model_P: np.ndarray
    st_y: np.ndarray
    quadrature: np.ndarray


def coordinate_systems(pairs: Sequence[Marker]) -> CoordinateSystems:
    """Build every marker's coordinate systems once (§5.1, §5.3), with perpendicular ordinates."""
    if len(pairs) == 0:
        raise ValueError("the warp needs at least one marker pair")
    parts: dict[str, list[np.ndarray]] = {k: [] for k in CoordinateSystems.__dataclass_fields__}
    for marker in pairs:
        if isinstance(marker, MarkerPairSamples):
            st_norm = np.linalg.norm(marker.model_st_tangent, axis=1, keepdims=True)
            st_x = np.divide(marker.model_st_tangent, st_norm, out=np.zeros_like(marker.model_st_tangent),
                             where=st_norm > 0)
            rows = dict(model_xy=marker.model_xy, model_x=_unit(marker.name, "model_tangent", marker.model_tangent),
                        drawing_xy=marker.drawing_xy,
                        drawing_x=_unit(marker.name, "drawing_tangent", marker.drawing_tangent),
                        model_P=marker.model_P, st_y=_perpendicular(st_x), quadrature=marker.weight * marker.quadrature)
        elif isinstance(marker, MarkerPointSamples):
            rows = dict(model_xy=marker.model_xy[None],
                        model_x=_unit(marker.name, "model_direction", marker.model_direction[None]),
                        drawing_xy=marker.drawing_xy[None],
                        drawing_x=_unit(marker.name, "drawing_direction", marker.drawing_direction[None]),
                        model_P=marker.model_P[None], st_y=np.zeros((1, 2)), quadrature=np.array([marker.weight]))
        else:
            raise TypeError(f"pairs must be MarkerPairSamples or MarkerPointSamples, got {type(marker).__name__}")
        rows["model_y"] = _perpendicular(rows["model_x"])
        rows["drawing_y"] = _perpendicular(rows["drawing_x"])
        for key, value in rows.items():
            parts[key].append(value)
    return CoordinateSystems(**{k: np.concatenate(v) for k, v in parts.items()})


def _complex(v: np.ndarray) -> np.ndarray:
    """Plane vectors (K, 2) as complex numbers x + iy, so that rotations are products."""
    return v[:, 0] + 1j * v[:, 1]


def adjust_ordinates(systems: CoordinateSystems, between: np.ndarray, *, epsilon_adj: float = 1e-4,
                     f_adj: float = 2.5) -> CoordinateSystems:
    """§6.4's ordinate direction adjustment of every drawing coordinate system.

    For the system at D(s), each system t (of every marker curve, unweighted by w_i) proposes
    ŷ'_d(t): the rotation taking ŷ_m(t) to ŷ_m(s), applied to ŷ_d(t). In the plane that is
    ŷ_m(s) turned by the angle from x̂_m(t) to x̂_d(t), r(t) = x̂_d(t) / x̂_m(t) as unit complex
    numbers, so eq. (5) is ŷ'_d(s) = (sum_t c'(t) r(t) / sum_t c'(t)) ŷ_m(s), renormalised, with

        c'(t) = (1 - |ŷ_p(s) · ŷ_p(t)|) / (ε' + d'(s, t)^f')

    (the printed denominator's "c' + d'(t)f'" is a typo for ε' + d'(t)^f'). The absolute
    value makes c' independent of each marker's arbitrary orientation; the paper's signed
    form would give antiparallel systems (opposite borders of a carpet) twice the weight of
    perpendicular ones, which §6.4's stated intent ("larger when ... perpendicular") rules
    out. Where every contributing system is parallel in parameter space to s (sum c' ≈ 0:
    below 1e-9 of its largest possible value K / ε') or the proposals cancel, the orthogonal
    ŷ_d is kept, as the paper says.

    Parameters
    ----------
    systems : CoordinateSystems
        From :func:`coordinate_systems`.
    between : (K, K)
        d'(s, t): distances between the systems' model points, relative to the reference
        length (computed as for the warp's d, §5.1).
    epsilon_adj, f_adj : float
        ε' and f'.
    """
    if not (epsilon_adj > 0 and f_adj > 0):
        raise ValueError(f"epsilon_adj and f_adj must be positive, got {epsilon_adj}, {f_adj}")
    has_st = np.any(systems.st_y != 0.0, axis=1)
    if not np.any(has_st):
        return systems
    idx = np.flatnonzero(has_st)
    st_y = systems.st_y[idx]
    c_adj = np.power(between if len(idx) == len(has_st) else between[np.ix_(idx, idx)], f_adj)
    c_adj += epsilon_adj                                                    # ε' + d'^f'
    dots = np.multiply.outer(st_y[:, 0], st_y[:, 0])
    dots += np.multiply.outer(st_y[:, 1], st_y[:, 1])                       # ŷ_p(s) · ŷ_p(t)
    np.abs(dots, out=dots)
    np.subtract(1.0, dots, out=dots)
    np.divide(dots, c_adj, out=c_adj)                                       # c'(s, t)
    rotation = _complex(systems.drawing_x[idx]) / _complex(systems.model_x[idx])
    total = c_adj.sum(axis=1)
    sums = c_adj @ np.stack([rotation.real, rotation.imag], axis=1)
    mean_rotation = (sums[:, 0] + 1j * sums[:, 1]) / np.where(total > 0, total, 1.0)
    turned = mean_rotation * _complex(systems.model_y[idx])
    # sum c' is "about 0" below 1e-9 of its largest possible value, K / ε'
    keep = (total > 1e-9 * len(idx) / epsilon_adj) & (np.abs(turned) > 1e-9)
    drawing_y = systems.drawing_y.copy()
    adjusted = turned[keep] / np.abs(turned[keep])
    drawing_y[idx[keep]] = np.stack([adjusted.real, adjusted.imag], axis=1)
    return replace(systems, drawing_y=drawing_y)


def _check_points(p_xy, p_world) -> tuple[np.ndarray, np.ndarray]:
    p_xy = np.asarray(p_xy, dtype=np.float64)
    p_world = np.asarray(p_world, dtype=np.float64)
    if p_xy.ndim != 2 or p_xy.shape[1] != 2:
        raise ValueError(f"p_xy must have shape (N, 2), got {p_xy.shape}")
    if p_world.shape != (len(p_xy), 3):
        raise ValueError(f"p_world must have shape (N, 3) = ({len(p_xy)}, 3), got {p_world.shape}")
    for what, a in (("p_xy", p_xy), ("p_world", p_world)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{what} contains NaN or infinite values")
    return p_xy, p_world


def _diagonal(points: np.ndarray) -> float:
    """The bounding-box diagonal, the box aligned with the points' principal axes for 2-D
    points (so a rotated drawing gets the same length; a world-space box is the model's own)."""
    if points.shape[1] == 2 and len(points) > 1:
        centred = points - points.mean(axis=0)
        points = centred @ np.linalg.svd(centred, full_matrices=False)[2].T
    return float(np.linalg.norm(np.ptp(points, axis=0)))


def warp_screen_points(
    p_xy, p_world, pairs: Sequence[Marker], *, epsilon: float = 1e-4, f: float = 2.5,
    distance: Distance = "world", surface_distances: SurfaceDistances | None = None,
    reference_length: float | None = None, ordinate_adjustment: bool = True,
    epsilon_adj: float = 1e-4, f_adj: float = 2.5, method: Method = "fast",
    exact: bool = False, exact_radius: float = 0.25,
) -> np.ndarray:
    """Warp screen points by eqs. (1)–(4) of paper §5, with §6.3 marker points and §6.4.

    Parameters
    ----------
    p_xy : (N, 2)
        The points' image-space positions (the projected vertices).
    p_world : (N, 3)
        The 3-D points under them on the undeformed reference mesh (world space).
    pairs : sequence of MarkerPairSamples and MarkerPointSamples
        The marker pairs (and §6.3 marker points), with weights w_i.
    epsilon, f : float
        ε and f of eq. (3), for distances relative to ``reference_length`` (§6.1: ε = 1e-4,
        f between 2 and 3).
    distance : {"world", "surface", "screen"}
        d(t): world-space distance on the reference mesh, distance along its surface
        (``surface_distances`` required), or the 2-D image distance of traditional warps.
        Points that no marker sample reaches along the surface (a separate piece of the
        mesh) are warped with world distance.
    surface_distances : SurfaceDistances, optional
        For ``distance="surface"``: ``to_vertices`` (K, N) from every marker sample (all
        markers' samples concatenated in order) to every point, ``between_sources`` (K, K);
        world units. See :func:`marker_surface_distances`.
    reference_length : float, optional
        The length distances are divided by: by default the bounding-box diagonal of
        ``p_world`` (for ``distance="screen"``, of ``p_xy`` in its principal axes, so that it
        turns with the image). Pass the whole model's when the points are only part of it.
    ordinate_adjustment : bool
        Apply §6.4 (:func:`adjust_ordinates`) with ``epsilon_adj``, ``f_adj`` (ε', f').
    method : {"fast", "reference"}
        "reference" evaluates eq. (1) per sample in float64; "fast" evaluates the weights
        c_i(t) in float32 and sums eq. (4) as one matrix product, using that eq. (1) is
        affine in p: q_i(t) = p + (A - I)(p - M) + (D - M) with A = x̂_d x̂_mᵀ + ŷ_d ŷ_mᵀ.
        They agree to about 1e-7 of the drawing's size.
    exact : bool
        Add the second stage (:mod:`celtex.nodes.warp_exact`): eq. (4)'s residuals at the
        marker samples, interpolated by a field that is 0 farther than ``exact_radius`` (ρ,
        relative to ``reference_length``) from every sample, so that every sample of every
        marker lands on its drawing point. False is the paper's warp as printed.

    Returns
    -------
    q_xy : (N, 2) float64
        The warped image-space points.
    """
    p_xy, p_world = _check_points(p_xy, p_world)
    if not (epsilon > 0 and f > 0):
        raise ValueError(f"epsilon and f must be positive, got {epsilon}, {f}")
    if distance not in ("world", "surface", "screen"):
        raise ValueError(f"distance must be 'world', 'surface' or 'screen', got {distance!r}")
    if method not in ("fast", "reference"):
        raise ValueError(f"method must be 'fast' or 'reference', got {method!r}")
    systems = coordinate_systems(pairs)
    K = len(systems.quadrature)
    if reference_length is None:
        reference_length = _diagonal(p_xy if distance == "screen" else p_world)
    if not (np.isfinite(reference_length) and reference_length > 0):
        raise ValueError(f"reference_length must be positive, got {reference_length} (a degenerate model?)")

    if distance == "surface":
        if surface_distances is None:
            raise ValueError("distance='surface' needs surface_distances (see marker_surface_distances)")
        to_points = np.asarray(surface_distances.to_vertices)
        between = np.asarray(surface_distances.between_sources, dtype=np.float64) / reference_length
        if to_points.shape != (K, len(p_xy)) or between.shape != (K, K):
            raise ValueError(f"surface_distances must be ({K}, {len(p_xy)}) and ({K}, {K}) for {K} marker samples "
                             f"and {len(p_xy)} points, got {to_points.shape} and {between.shape}")
    else:
        to_points = None
        origins = systems.model_xy if distance == "screen" else systems.model_P
        between = cdist(origins, origins) / reference_length
    if ordinate_adjustment:
        systems = adjust_ordinates(systems, between, epsilon_adj=epsilon_adj, f_adj=f_adj)

    q = np.empty_like(p_xy)
    chunk = max(1, CHUNK_ELEMENTS // K)
    if method == "fast":
        kernel = partial(_warp_chunk_fast, systems=systems, coefficients=_affine_coefficients(systems),
                         distance=distance, length=reference_length, epsilon=epsilon, f=f)
    else:
        kernel = partial(_warp_chunk_reference, systems=systems, distance=distance, length=reference_length,
                         epsilon=epsilon, f=f)
    with np.errstate(invalid="ignore"):  # 0 / 0 only where no sample reaches: replaced below
        for start in range(0, len(p_xy), chunk):
            rows = slice(start, start + chunk)
            q[rows] = kernel(p_xy[rows], p_world[rows], None if to_points is None else to_points[:, rows].T)
    if to_points is not None:
        # parts of the mesh that no marker sample reaches along the surface (a separate piece)
        unreached = ~np.isfinite(to_points).any(axis=0)
        if np.any(unreached):
            q[unreached] = kernel(p_xy[unreached], p_world[unreached], None, distance="world")
    if exact:
        residuals = systems.drawing_xy - kernel(systems.model_xy, systems.model_P,
                                                None if to_points is None else surface_distances.between_sources.T)
        screen = distance == "screen"
        q += exact_correction(p_xy if screen else p_world, pairs, systems.model_xy if screen else systems.model_P,
                              residuals, radius=exact_radius, length=reference_length, screen=screen,
                              distances=to_points)
    return q


def _warp_chunk_reference(p_xy, p_world, surface, *, systems: CoordinateSystems, distance, length, epsilon, f):
    """Eqs. (1)–(4) as written, in float64: q(t) per sample, then the c-weighted average."""
    if distance == "surface":
        d = surface / length
    elif distance == "screen":
        d = cdist(p_xy, systems.model_xy) / length
    else:
        d = cdist(p_world, systems.model_P) / length
    offset = p_xy[:, None, :] - systems.model_xy[None]                     # p - M(t)
    x = np.einsum("nkc,kc->nk", offset, systems.model_x)
    y = np.einsum("nkc,kc->nk", offset, systems.model_y)
    q_t = systems.drawing_xy + x[..., None] * systems.drawing_x + y[..., None] * systems.drawing_y  # eq. (1)
    weights = systems.quadrature / (epsilon + d ** f)                       # w_i c_i(t) dt, eq. (3)
    return np.einsum("nk,nkc->nc", weights, q_t) / weights.sum(axis=1, keepdims=True)  # eq. (4)


def _warp_chunk_fast(p_xy, p_world, surface, *, systems: CoordinateSystems, coefficients, distance, length, epsilon, f):
    """Eq. (4) as one float32 matrix product over samples (see warp_screen_points, method)."""
    n, k = len(p_xy), len(systems.quadrature)
    d_pow = np.empty((n, k), dtype=np.float32)
    if distance == "surface":
        np.divide(surface, length, out=d_pow, casting="same_kind")
        exponent = f
    else:
        a, b = (p_xy, systems.model_xy) if distance == "screen" else (p_world, systems.model_P)
        d_pow[...] = cdist(a / length, b / length, "sqeuclidean")            # d^2, exact in float64
        exponent = f / 2
    np.power(d_pow, np.float32(exponent), out=d_pow)
    np.add(d_pow, np.float32(epsilon), out=d_pow)
    weights = np.divide(systems.quadrature.astype(np.float32), d_pow, out=d_pow)  # w_i c_i(t) dt
    coefficients, centre = coefficients
    sums = (weights @ coefficients).astype(np.float64)                      # (n, 7)
    rel = p_xy - centre
    lin = sums[:, :4].reshape(-1, 2, 2)
    return p_xy + (np.einsum("nij,nj->ni", lin, rel) + sums[:, 4:6]) / sums[:, 6:7]


def _affine_coefficients(systems: CoordinateSystems) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, eq. (1) as p -> p + (A - I)(p - centre) + e: rows [(A - I) flat, e, 1] (K, 7)."""
    centre = systems.model_xy.mean(axis=0)
    a = (np.einsum("ki,kj->kij", systems.drawing_x, systems.model_x)
         + np.einsum("ki,kj->kij", systems.drawing_y, systems.model_y) - np.eye(2))
    e = systems.drawing_xy - systems.model_xy - np.einsum("kij,kj->ki", a, systems.model_xy - centre)
    coefficients = np.concatenate([a.reshape(-1, 4), e, np.ones((len(e), 1))], axis=1)
    return coefficients.astype(np.float32), centre


def marker_surface_distances(points_world, triangles, pairs: Sequence[Marker], *, radius: float = 3.0,
                             spacing: float = 1.0) -> SurfaceDistances:
    """Surface distances on the reference mesh from every marker sample to every vertex (§5.1).

    The sources are the markers' ``model_P`` in the order :func:`coordinate_systems` uses, so
    the result fits ``warp_screen_points(..., distance="surface")`` for these vertices.

    Samples are usually denser than the mesh, so dijkstra runs only from *anchor* samples:
    along each curve, the first sample, each one that starts a new stretch of ``spacing``
    median mesh-edge lengths of 3-D arc length, and an open curve's last (marker points are
    anchors). The other samples' distances are interpolated linearly in arc length between
    their two anchors. At one edge's spacing that changes distances beyond two edges by 0.1 %
    on average and 2.8 % at worst on the test ball (the graph's own error: 0.4 %, 2.5 %), and
    nearer ones by at most half an edge, where ε dominates eq. (3) anyway; on a carpet sampled
    at about two samples per edge it halves the time. ``spacing=0`` runs from every sample.

    Parameters
    ----------
    points_world : (V, 3)
    triangles : (T, 3) int
    pairs : sequence of MarkerPairSamples and MarkerPointSamples
    radius : float
        :func:`~celtex.nodes.surface_distance.surface_distances`' chord radius in mesh-edge
        lengths (3: 0.4 % mean error; 2: 1.7 %, about twice as fast).
    spacing : float
        Anchor spacing in median mesh-edge lengths.
    """
    if not spacing >= 0:
        raise ValueError(f"spacing must be zero or positive, got {spacing}")
    step = spacing * surface_distance.median_edge_length(points_world, triangles)
    interpolate, anchors = _anchor_interpolation(pairs, step)
    from_anchors = surface_distance.surface_distances(points_world, triangles, anchors,
                                                      targets=coordinate_systems(pairs).model_P, radius=radius)
    return SurfaceDistances(to_vertices=np.asarray(interpolate @ from_anchors.to_vertices, dtype=np.float32),
                            between_sources=np.asarray(interpolate @ from_anchors.between_sources))


def _anchor_interpolation(pairs: Sequence[Marker], step: float) -> tuple[csr_matrix, np.ndarray]:
    """Anchors every ``step`` of 3-D arc length along each marker, and the sparse (K, A)
    matrix that interpolates all K samples linearly in arc length from the A anchors."""
    rows, cols, weights, anchors = [], [], [], []
    first = base = 0
    for marker in pairs:
        P = np.atleast_2d(marker.model_P)
        closed = isinstance(marker, MarkerPairSamples) and marker.closed
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
        if step > 0:
            keep = np.concatenate([[True], np.floor(arc[1:] / step) > np.floor(arc[:-1] / step)])
        else:
            keep = np.ones(len(P), dtype=bool)
        keep[-1] |= not closed
        local = np.flatnonzero(keep)
        at = arc[local]
        # arc length at each anchor's successor (a closed curve's last anchor: round to the first)
        at_next = np.append(at[1:], arc[-1] + np.linalg.norm(P[-1] - P[0]) if closed else at[-1])
        k = np.arange(len(P))
        pos = np.searchsorted(local, k, side="right") - 1
        span = at_next[pos] - at[pos]
        lam = np.divide(arc - at[pos], span, out=np.zeros(len(P)), where=span > 0)
        for col, weight in ((base + pos, 1.0 - lam), (base + (pos + 1) % len(local), lam)):
            rows.append(first + k[weight > 0])
            cols.append(col[weight > 0])
            weights.append(weight[weight > 0])
        anchors.append(P[local])
        first += len(P)
        base += len(local)
    matrix = csr_matrix((np.concatenate(weights).astype(np.float32), (np.concatenate(rows), np.concatenate(cols))),
                        shape=(first, base))
    return matrix, np.concatenate(anchors)


def warp_mesh_points(
    points_world, camera: Camera, pairs: Sequence[Marker], *, triangles=None,
    distance: Distance = "world", surface_distances: SurfaceDistances | None = None, **options,
) -> np.ndarray:
    """Warp a mesh's vertices in the image plane, keeping each one's camera depth (paper §5).

    Projects the undeformed vertices, warps their screen points with
    :func:`warp_screen_points` (``options`` pass through: epsilon, f, ordinate_adjustment,
    epsilon_adj, f_adj, method, reference_length, exact, exact_radius) and puts each vertex
    back on the camera ray through its warped point at its original depth.

    Parameters
    ----------
    points_world : (V, 3)
        The reference mesh's vertices in world space.
    camera : Camera
        The frame's camera.
    pairs : sequence of MarkerPairSamples and MarkerPointSamples
    triangles : (T, 3) int, optional
        Needed for ``distance="surface"`` unless ``surface_distances`` is given.
    distance, surface_distances
        As for :func:`warp_screen_points`.

    Returns
    -------
    (V, 3) float64
        The warped vertices in world space: same depths, screen positions warped.
    """
    points_world = np.asarray(points_world, dtype=np.float64)
    if points_world.ndim != 2 or points_world.shape[1] != 3:
        raise ValueError(f"points_world must have shape (V, 3), got {points_world.shape}")
    if distance == "surface" and surface_distances is None:
        if triangles is None:
            raise ValueError("distance='surface' needs the mesh's triangles (or precomputed surface_distances)")
        surface_distances = marker_surface_distances(points_world, triangles, pairs)
    xy, depth = camera.project(points_world)
    q = warp_screen_points(xy, points_world, pairs, distance=distance, surface_distances=surface_distances,
                           **options)
    return camera.unproject(q, depth)
