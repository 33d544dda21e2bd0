"""The warp's equations (nodes/warp_equations.py) on cases small enough to work by hand.

Each case is built so that eqs. (1)–(4) of paper §5 (and §6.3, §6.4) have a closed form:

- a drawing that is a rigid motion of the model: every tentative point q_i(t) of eq. (1) is
  the moved point, so their weighted average is too, whatever the weights;
- marker points (§6.3) and pairs whose drawing abscissae are their model ones: each q_i(t)
  is then p moved by (D - M) (turned, for a marker point given directions), and eq. (4) is
  a weighted mean of known moves with the weights w_i dt / (ε + d^f) written out below;
- §6.4's eq. (5) with straight markers, where each proposal is a known turn.

A few dozen points and samples each: the whole file runs in about a second, so it runs
first for the warp's mutants (mutants/targets.toml).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from celtex.nodes import warp_equations
from celtex.nodes.surface_distance import SurfaceDistances
from celtex.nodes.warp_equations import (
    MarkerPairSamples,
    MarkerPointSamples,
    adjust_ordinates,
    coordinate_systems,
    warp_screen_points,
)

METHODS = ["fast", "reference"]
# measured below: the reference path is float64 throughout (at most 1.7e-13 px off the closed
# forms here); the fast one takes the weights in float32 (at most 5.5e-5 px over moves of
# up to 40 px and points 400 px from the origin: a few float32 epsilons)
TOLERANCE = {"fast": 2e-4, "reference": 1e-9}


def _rotation(degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _points(n: int = 40, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Screen points and unrelated 3-D points under them (the warp takes both as given)."""
    rng = np.random.default_rng(seed)
    return rng.uniform([100, 80], [420, 330], (n, 2)), rng.uniform([-1.0, -0.5, 0.0], [1.5, 1.0, 0.4], (n, 3))


def _eq4(d: np.ndarray, weights: np.ndarray, moves: np.ndarray, *, epsilon: float, f: float) -> np.ndarray:
    """Eq. (4) for tentative points q_k = p + moves[:, k]: the mean of the moves under the
    weights w_k / (ε + d_k^f) of eq. (3); d (N, K) relative distances, moves (N, K, 2)."""
    c = weights / (epsilon + d ** f)
    return np.einsum("nk,nkc->nc", c, moves) / c.sum(axis=1, keepdims=True)


# --- eq. (1): the coordinate systems -----------------------------------------------------------

def _arc_pair(name, centre, radius, angles, motion, st_direction) -> MarkerPairSamples:
    """A model marker on an arc, drawn moved by the rigid ``motion`` (rotation, shift)."""
    rotation, shift = motion
    xy = np.asarray(centre) + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    tangent = np.stack([-np.sin(angles), np.cos(angles)], axis=1)
    t = np.linspace(0.0, 1.0, len(angles))
    return MarkerPairSamples(name, model_xy=xy, model_tangent=tangent,
                             model_P=np.column_stack([xy / 100.0, 0.3 * t]),
                             model_st=0.5 * t[:, None] * np.asarray(st_direction), model_st_tangent=np.tile(st_direction, (len(t), 1)),
                             drawing_xy=xy @ rotation.T + shift, drawing_tangent=tangent @ rotation.T)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("distance", ["world", "screen", "surface"])
def test_a_rigidly_moved_drawing_moves_every_point_by_that_motion(method, distance):
    """Eq. (1): where the drawing is the model's projection turned by 35° and shifted, every
    system's tentative point q(t) = D(t) + x x̂_d + y ŷ_d is the moved p, so eq. (4) gives the
    moved p whatever the weights; §6.4 changes nothing either (every system proposes the
    same turn, which takes ŷ_m(s) to ŷ_d(s)). Two arcs, perpendicular in parameter space,
    make the systems' axes differ from sample to sample and from marker to marker."""
    motion = (_rotation(35.0), np.array([40.0, -25.0]))
    pairs = [_arc_pair("arc", (260, 200), 120.0, np.linspace(0.2, 2.0, 17), motion, (1.0, 0.0)),
             _arc_pair("bow", (240, 230), 60.0, np.linspace(3.0, 4.5, 11), motion, (0.0, 1.0))]
    p_xy, p_world = _points()
    surface = None
    if distance == "surface":
        K = 17 + 11
        model_P = coordinate_systems(pairs).model_P
        surface = SurfaceDistances(to_vertices=1.3 * cdist(model_P, p_world), between_sources=1.3 * cdist(model_P, model_P))
        assert surface.to_vertices.shape == (K, len(p_xy))
    expected = p_xy @ motion[0].T + motion[1]
    for adjust in (False, True):
        q = warp_screen_points(p_xy, p_world, pairs, distance=distance, surface_distances=surface, method=method,
                               ordinate_adjustment=adjust, epsilon=1e-2, f=2.5)
        assert np.abs(q - expected).max() < TOLERANCE[method], adjust
    assert np.abs(expected - p_xy).max() > 100.0  # the motion moves the points far


# --- eqs. (3) and (4): the weights -------------------------------------------------------------

def _pins(directions: bool) -> tuple[list[MarkerPointSamples], np.ndarray, np.ndarray]:
    """Three §6.3 marker points (turned by 0°, 30° and -50° where ``directions``), their
    weights w and their model points P."""
    model_xy = np.array([[150.0, 120.0], [380.0, 140.0], [260.0, 300.0]])
    model_P = np.array([[-0.8, 0.1, 0.0], [1.2, -0.3, 0.2], [0.3, 0.9, 0.35]])
    drawing_xy = model_xy + [[12.0, -7.0], [-4.0, 9.0], [20.0, 15.0]]
    weights = np.array([1.0, 2.5, 0.7])
    turns = [0.0, 30.0, -50.0] if directions else [0.0, 0.0, 0.0]
    model_direction = np.array([[1.0, 0.0], [0.6, 0.8], [0.0, -1.0]]) if directions else np.tile([1.0, 0.0], (3, 1))
    pins = [MarkerPointSamples(f"pin {k}", model_xy=model_xy[k], model_P=model_P[k], drawing_xy=drawing_xy[k],
                               weight=weights[k], model_direction=model_direction[k],
                               drawing_direction=_rotation(turns[k]) @ model_direction[k]) for k in range(3)]
    return pins, weights, model_P


def _pin_moves(pins, p_xy) -> np.ndarray:
    """Eq. (1) for each marker point: q_k = D_k + R_k (p - M_k), as moves q_k - p (N, K, 2)."""
    moves = []
    for pin in pins:
        a = np.arctan2(pin.drawing_direction[1], pin.drawing_direction[0]) - np.arctan2(pin.model_direction[1],
                                                                                        pin.model_direction[0])
        q = pin.drawing_xy + (p_xy - pin.model_xy) @ _rotation(np.degrees(a)).T
        moves.append(q - p_xy)
    return np.stack(moves, axis=1)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("distance", ["world", "screen", "surface"])
def test_marker_points_warp_by_eqs_3_and_4_in_closed_form(method, distance):
    """Eq. (4) over three marker points is the mean of their eq. (1) points under the
    weights w_k / (ε + d_k^f), d_k relative to the reference length: for every ε and f
    tried, each distance (3-D, on screen, or given along the surface) and marker points
    that turn as well as move."""
    p_xy, p_world = _points()
    length = 2.0
    for directions in (False, True):
        pins, weights, model_P = _pins(directions)
        model_xy = np.array([pin.model_xy for pin in pins])
        surface = SurfaceDistances(to_vertices=cdist(model_P, p_world) + [[0.2], [0.05], [0.4]],
                                   between_sources=cdist(model_P, model_P))
        d = {"world": cdist(p_world, model_P), "screen": cdist(p_xy, model_xy),
             "surface": surface.to_vertices.T}[distance] / length
        for epsilon, f in [(1e-4, 2.5), (1e-2, 2.0), (0.3, 3.7)]:
            q = warp_screen_points(p_xy, p_world, pins, distance=distance, surface_distances=surface, method=method,
                                   reference_length=length, epsilon=epsilon, f=f)
            expected = p_xy + _eq4(d, weights, _pin_moves(pins, p_xy), epsilon=epsilon, f=f)
            assert np.abs(q - expected).max() < TOLERANCE[method], (directions, epsilon, f)


def test_the_default_reference_length_is_the_3d_box_diagonal_or_the_screen_box_in_its_own_axes():
    """§5.1's relative distances: without ``reference_length``, d is divided by the diagonal
    of the world-axes box of the 3-D points, or for screen distance by that of the screen
    points' box in their principal axes: here a 300 x 40 px rectangle turned by 25°, its
    corners, edge midpoints and centre, whose principal axes are its own, diagonal 302.7 px."""
    pins, weights, model_P = _pins(False)
    model_xy = np.array([pin.model_xy for pin in pins])
    p_xy, p_world = _points()
    box = np.linalg.norm(p_world.max(axis=0) - p_world.min(axis=0))
    expected = p_xy + _eq4(cdist(p_world, model_P) / box, weights, _pin_moves(pins, p_xy), epsilon=1e-2, f=2.5)
    q = warp_screen_points(p_xy, p_world, pins, method="reference", epsilon=1e-2, f=2.5)
    assert np.abs(q - expected).max() < 1e-9

    corners = np.array([[x, y] for x in (-150.0, 0.0, 150.0) for y in (-20.0, 0.0, 20.0)])
    rect = corners @ _rotation(25.0).T + [260.0, 210.0]
    expected = rect + _eq4(cdist(rect, model_xy) / np.hypot(300.0, 40.0), weights, _pin_moves(pins, rect),
                           epsilon=1e-2, f=2.5)
    q = warp_screen_points(rect, np.zeros((len(rect), 3)), pins, distance="screen", method="reference", epsilon=1e-2, f=2.5)
    assert np.abs(q - expected).max() < 1e-9
    # the world-axes box of the turned rectangle is longer (measured 331.6 px): it would change the warp
    assert np.linalg.norm(np.ptp(rect, axis=0)) > 1.05 * np.hypot(300.0, 40.0)


def _translated_pair(name, xy, moves, *, closed, weight, st_direction=(1.0, 0.0)) -> MarkerPairSamples:
    """A pair whose drawing samples are its model samples moved by ``moves``, with the model's
    abscissae: each sample's q(t) is p + move (eq. 1 with no turn)."""
    xy = np.asarray(xy, float)
    tangent = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0) if closed else np.gradient(xy, axis=0)
    n = len(xy)
    return MarkerPairSamples(name, model_xy=xy, model_tangent=tangent, model_P=np.column_stack([xy / 100.0, np.zeros(n)]),
                             model_st=np.linspace(0, 1, n)[:, None] * st_direction,
                             model_st_tangent=np.tile(st_direction, (n, 1)), drawing_xy=xy + moves,
                             drawing_tangent=tangent, weight=weight, closed=closed)


@pytest.mark.parametrize("method", METHODS)
def test_a_pair_s_samples_enter_eq4_with_its_weight_times_the_trapezoid_rule(method):
    """Eq. (4)'s integrals by the trapezoid rule (§5.3): an open pair's five samples weigh
    w dt = w/4 each, w/8 at its two ends; a closed pair's four samples w/4 each (periodic,
    no repeated end). Each sample moves by its own vector, so the warp is their mean under
    those weights and eq. (3)'s c(t), in closed form; with §6.4 or without (each system
    proposes no turn, so the ordinates stay as they are)."""
    rng = np.random.default_rng(8)
    open_moves, closed_moves = rng.uniform(-30, 30, (5, 2)), rng.uniform(-30, 30, (4, 2))
    line = np.column_stack([np.linspace(120, 400, 5), np.linspace(100, 140, 5)])
    square = np.array([[200.0, 220.0], [300.0, 220.0], [300.0, 320.0], [200.0, 320.0]])
    pairs = [_translated_pair("open", line, open_moves, closed=False, weight=1.5),
             _translated_pair("closed", square, closed_moves, closed=True, weight=0.6, st_direction=(0.0, 1.0))]
    dt = np.r_[np.array([0.5, 1, 1, 1, 0.5]) / 4 * 1.5, np.full(4, 0.6 / 4)]
    p_xy, p_world = _points()
    model_P = np.concatenate([pair.model_P for pair in pairs])
    d = cdist(p_world, model_P) / 2.0
    moves = np.broadcast_to(np.concatenate([open_moves, closed_moves]), (len(p_xy), 9, 2))
    expected = p_xy + _eq4(d, dt, moves, epsilon=1e-2, f=2.5)
    for adjust in (False, True):
        q = warp_screen_points(p_xy, p_world, pairs, reference_length=2.0, epsilon=1e-2, f=2.5, method=method,
                               ordinate_adjustment=adjust)
        assert np.abs(q - expected).max() < TOLERANCE[method], adjust


def test_points_no_marker_reaches_along_the_surface_are_warped_with_world_distance():
    """Where every surface distance to a point is infinite (a piece of the mesh the markers
    are not on), eq. (3) takes that point's world distance instead."""
    pins, weights, model_P = _pins(True)
    p_xy, p_world = _points(12)
    along = cdist(model_P, p_world) + 0.3
    along[:, [2, 7]] = np.inf
    surface = SurfaceDistances(to_vertices=along, between_sources=cdist(model_P, model_P))
    d = along.T / 2.0
    d[[2, 7]] = cdist(p_world[[2, 7]], model_P) / 2.0
    expected = p_xy + _eq4(d, weights, _pin_moves(pins, p_xy), epsilon=1e-2, f=2.5)
    for method in METHODS:
        q = warp_screen_points(p_xy, p_world, pins, distance="surface", surface_distances=surface, reference_length=2.0,
                               epsilon=1e-2, f=2.5, method=method)
        assert np.abs(q - expected).max() < TOLERANCE[method], method


@pytest.mark.parametrize("method", METHODS)
def test_the_points_are_warped_in_chunks_that_change_nothing(method, monkeypatch):
    """The vertices go through eq. (4) in chunks that bound the memory: chunks of 7 points
    (the 40 points in six and a remainder) give the closed form too."""
    pins, weights, model_P = _pins(True)
    p_xy, p_world = _points()
    monkeypatch.setattr(warp_equations, "CHUNK_ELEMENTS", 7 * len(pins))
    q = warp_screen_points(p_xy, p_world, pins, reference_length=2.0, epsilon=1e-2, f=2.5, method=method)
    expected = p_xy + _eq4(cdist(p_world, model_P) / 2.0, weights, _pin_moves(pins, p_xy), epsilon=1e-2, f=2.5)
    assert np.abs(q - expected).max() < TOLERANCE[method]


@pytest.mark.parametrize("distance", ["world", "screen", "surface"])
def test_the_exact_warp_puts_every_marker_sample_on_its_drawing_point(distance):
    """With ``exact``, eq. (4)'s residual at each sample is added back there: every marker
    point and pair sample lands on its drawing point. Farther than the radius ρ from every
    sample, by the warp's own distance, the warp is eq. (4)'s: a point half a pixel from a
    sample on screen but far from it in 3-D is corrected under screen distance only, one
    beside it in 3-D but far on screen under world or surface distance only."""
    pins, _, _ = _pins(True)
    rng = np.random.default_rng(5)
    pair = _translated_pair("open", np.column_stack([np.linspace(120, 400, 9), np.full(9, 100.0)]),
                            rng.uniform(-10, 10, (9, 2)), closed=False, weight=1.0)
    markers = [pair, *pins]
    systems = coordinate_systems(markers)
    far_xy, far_P = [900.0, 900.0], [30.0, 30.0, 30.0]
    near_xy, near_P = systems.model_xy[0] + [0.5, 0.0], systems.model_P[0] + [0.01, 0.0, 0.0]
    p_xy = np.vstack([systems.model_xy, [near_xy, far_xy, far_xy]])       # then: near on screen,
    p_world = np.vstack([systems.model_P, [far_P, near_P, far_P]])       # near in 3-D, far in both
    surface = None
    if distance == "surface":
        surface = SurfaceDistances(to_vertices=cdist(systems.model_P, p_world),
                                   between_sources=cdist(systems.model_P, systems.model_P))
    # ρ = 0.25 x 4: 1 px on screen, 1 unit in 3-D
    options = dict(distance=distance, surface_distances=surface, reference_length=4.0, exact_radius=0.25, epsilon=1.0)
    plain = warp_screen_points(p_xy, p_world, markers, **options)
    q = warp_screen_points(p_xy, p_world, markers, exact=True, **options)
    K = len(systems.model_xy)
    assert np.abs(q[:K] - systems.drawing_xy).max() < 2e-5  # measured 2.8e-6 px (the fast path's float32 weights)
    assert np.abs(plain[:K] - systems.drawing_xy).max() > 1.0  # eq. (4) alone misses them: measured 49 px, 2.2 on screen
    corrected = np.linalg.norm(q[K:] - plain[K:], axis=1)
    assert corrected[2] == 0.0
    if distance == "screen":
        assert corrected[0] > 0.3 and corrected[1] == 0.0, corrected  # measured 1.0 px
    else:
        assert corrected[1] > 10.0 and corrected[0] == 0.0, corrected  # measured 38 px


# --- §6.4: eq. (5) ----------------------------------------------------------------------------

def _straight(name, start, direction, st_direction, turn_deg: float, n: int = 9) -> MarkerPairSamples:
    """A straight marker 100 px along ``direction`` from ``start``, along ``st_direction`` in
    parameter space, drawn in place with its abscissae turned by ``turn_deg``."""
    t = np.linspace(0.0, 1.0, n)
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    xy = np.asarray(start, float) + 100.0 * t[:, None] * direction
    return MarkerPairSamples(name, model_xy=xy, model_tangent=np.tile(direction, (n, 1)),
                             model_P=np.column_stack([xy / 100.0, np.zeros(n)]),
                             model_st=0.5 * t[:, None] * np.asarray(st_direction, float),
                             model_st_tangent=np.tile(st_direction, (n, 1)), drawing_xy=xy,
                             drawing_tangent=np.tile(_rotation(turn_deg) @ direction, (n, 1)))


def test_eq5_turns_each_ordinate_by_the_weighted_mean_of_the_turns_across_it():
    """Eq. (5) with straight markers: each system t proposes turning ŷ_m(s) by its own
    drawn turn θ_t, with weight c'(s, t) = (1 - |ŷ_p(s) · ŷ_p(t)|) / (ε' + d'(s, t)^f').
    Marker A (unturned) runs along u; B (turned 20°) along v, 120 px to its right; C (turned
    40°) at 60° to u, 150 px below: A's ordinates take a mean of B's and C's turns weighted
    by distance (so it differs along A), B's and C's a mean of the others'. The expected
    ordinates are ŷ_m(s) turned by arg Σ_t c'(s, t) e^{iθ_t}, summed here system by system."""
    c_dir = (np.cos(np.radians(60.0)), np.sin(np.radians(60.0)))
    markers = [_straight("A", (100, 100), (1, 0), (1.0, 0.0), 0.0),
               _straight("B", (320, 60), (0, 1), (0.0, 1.0), 20.0),
               _straight("C", (100, 250), (1, -1), c_dir, 40.0)]
    turns = np.radians(np.repeat([0.0, 20.0, 40.0], 9))
    st_y = np.repeat([[0.0, 1.0], [-1.0, 0.0], [-c_dir[1], c_dir[0]]], 9, axis=0)  # ŷ_p: st direction turned 90°
    systems = coordinate_systems(markers)
    between = cdist(systems.model_P, systems.model_P) / 2.0
    for epsilon_adj, f_adj in [(1e-4, 2.5), (0.05, 1.5)]:
        adjusted = adjust_ordinates(systems, between, epsilon_adj=epsilon_adj, f_adj=f_adj)
        for s in range(len(turns)):
            c = (1.0 - np.abs(st_y @ st_y[s])) / (epsilon_adj + between[s] ** f_adj)
            turn = np.angle(np.sum(c * np.exp(1j * turns)))
            expected = _rotation(np.degrees(turn)) @ systems.model_y[s]
            np.testing.assert_allclose(adjusted.drawing_y[s], expected, atol=1e-12, err_msg=f"system {s}")
        angle_along_a = np.degrees(np.arctan2(adjusted.drawing_y[:9, 0], adjusted.drawing_y[:9, 1]))
        assert np.ptp(angle_along_a) > 1.0, angle_along_a  # the distances matter along A
