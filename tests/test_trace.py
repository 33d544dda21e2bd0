"""Trace: rough strokes snap onto ink centrelines (paper §4.4), on synthetic line art whose
centrelines are known analytically, and on one line of the JoSTC arm.

Each failure found on real ink has its small case here: a doubled line, an out-and-back spike
at a corner, a stroke point on a sharp corner, a stretch with no ink, a stroke leaving the
image. tests/test_trace_real_ink.py measures the same on whole JoSTC drawings."""

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt
from scipy.spatial import cKDTree

from celtex.graph.errors import BadInput
from celtex.nodes.fit import fit_trace
from celtex.nodes.imageio import read_image, write_exr
from celtex.nodes.scan import ink_matte
from celtex.nodes.markers_layer import read_traces
from celtex.nodes.trace import TraceNode, clip_stroke, scissors_cost, trace_stroke, trace_warnings

SHAPE = (200, 200)
Y, X = np.mgrid[0:SHAPE[0], 0:SHAPE[1]] + 0.5  # pixel centres


def _line_coverage(distance: np.ndarray, width: float) -> np.ndarray:
    """Box-filtered coverage of an anti-aliased line, from the centre distance (px)."""
    return np.clip(width / 2 + 0.5 - distance, 0.0, 1.0)


def _assert_chain_is_well_formed(result, stroke: np.ndarray) -> None:
    chain = result.chain
    assert chain.ndim == 2 and chain.shape[1] == 2
    assert np.all(chain % 1 == 0.5)  # pixel centres
    steps = np.abs(np.diff(chain, axis=0))
    assert steps.max() <= 1 and np.all(steps.sum(axis=1) > 0)  # 8-connected, no repeats
    # Ordered from the stroke's start to its end.
    # within snap_radius (10) across the line, and an end anchor may sit 2 px along it
    assert np.linalg.norm(chain[0] - stroke[0]) < 12 and np.linalg.norm(chain[-1] - stroke[-1]) < 12


# The line y = 0.4 x + 30, width 3 px; its unit normal.
SLOPE, INTERCEPT = 0.4, 30.0
NORMAL = np.array([-SLOPE, 1.0]) / np.hypot(SLOPE, 1.0)


def _line_distance(points: np.ndarray) -> np.ndarray:
    return np.abs(SLOPE * points[..., 0] - points[..., 1] + INTERCEPT) / np.hypot(SLOPE, 1.0)


def test_stroke_off_a_straight_line_snaps_onto_it() -> None:
    coverage = _line_coverage(_line_distance(np.stack([X, Y], -1)), 3.0)
    xs = np.linspace(15, 185, 7)
    offsets = np.array([3, -4, 6, -5, 4, -6, 3.5])  # 3-6 px either side
    stroke = np.stack([xs, SLOPE * xs + INTERCEPT], 1) + offsets[:, None] * NORMAL
    result = trace_stroke(coverage, stroke)
    _assert_chain_is_well_formed(result, stroke)
    assert result.fully_snapped and result.snapped.all()
    distance = _line_distance(result.chain)
    # pixel centres on a line of slope 0.4 lie up to 0.46 px off it: the chain's floor
    assert distance.mean() < 0.3 and distance.max() < 0.6  # 0.24 / 0.46 measured
    assert _line_distance(stroke).mean() > 3  # the stroke itself was well off


def test_stroke_off_a_curved_line_snaps_onto_it() -> None:
    centre, radius = np.array([100.0, 110.0]), 70.0
    coverage = _line_coverage(np.abs(np.hypot(X - centre[0], Y - centre[1]) - radius), 2.5)
    angles = np.linspace(0.3, 2.9, 9)
    offsets = np.array([4, -5, 6, -3, 5, -6, 4, -4, 3])
    stroke = centre + (radius + offsets)[:, None] * np.stack([np.cos(angles), -np.sin(angles)], 1)
    result = trace_stroke(coverage, stroke)
    _assert_chain_is_well_formed(result, stroke)
    assert result.fully_snapped
    distance = np.abs(np.linalg.norm(result.chain - centre, axis=1) - radius)
    assert distance.mean() < 0.3 and distance.max() < 0.6  # 0.22 / 0.50 measured
    swept = np.unwrap(np.arctan2(-(result.chain[:, 1] - centre[1]), result.chain[:, 0] - centre[0]))
    assert np.all(np.diff(swept) >= -1e-9)  # the chain runs along the arc, start to end, no doubling back


def test_thick_line_is_traced_along_its_middle() -> None:
    coverage = _line_coverage(_line_distance(np.stack([X, Y], -1)), 9.0)
    xs = np.linspace(20, 180, 5)
    stroke = np.stack([xs, SLOPE * xs + INTERCEPT], 1) + 5.0 * NORMAL
    result = trace_stroke(coverage, stroke)
    assert result.fully_snapped
    distance = _line_distance(result.chain)
    # the stroke's points lie on the line's edge; the path still runs down its middle
    assert distance.mean() < 0.3 and np.percentile(distance, 95) < 0.55  # 0.25 / 0.46 measured (0.41 mean before)
    assert distance.max() < 1.2  # 1.02 measured, at an end
    shared = trace_stroke(coverage, stroke, cost=scissors_cost(coverage))  # one cost per drawing
    np.testing.assert_array_equal(shared.chain, result.chain)


def test_stroke_far_from_ink_is_kept_as_drawn_and_reported() -> None:
    coverage = _line_coverage(_line_distance(np.stack([X, Y], -1)), 3.0)
    xs = np.array([20.0, 60.0, 100.0, 140.0])
    on_line = np.stack([xs, SLOPE * xs + INTERCEPT], 1) + 4.0 * NORMAL
    stroke = np.vstack([on_line[:2], [[150.0, 190.0], [30.0, 180.0]]])  # ends 50+ px from the line
    result = trace_stroke(coverage, stroke)
    assert result.unsnapped_segments == (1, 2)
    assert not result.fully_snapped
    _assert_chain_is_well_formed(result, stroke)
    # The snapped part is on the line; the rest runs straight along the drawn stroke.
    on_line = _line_distance(result.chain[result.snapped])
    assert on_line.mean() < 0.3 and on_line.max() < 0.6  # 0.24 / 0.46 measured
    tail = result.chain[~result.snapped]
    joint = result.chain[result.snapped][-1]  # stroke point 1, snapped onto the line
    drawn = np.vstack([np.linspace(joint, stroke[2], 500), np.linspace(stroke[2], stroke[3], 500)])
    assert cKDTree(drawn).query(tail)[0].max() < 1.0

    # Reported as one stretch, named by its stroke points, placed at its middle.
    ((text, where),) = trace_warnings(result, stroke, shape=SHAPE)
    assert "no ink near stroke points 1-3" in text and "kept as drawn" in text
    middle = stroke[2]  # the middle of points 1-3 by parameter
    assert np.allclose(where, middle) and f"x={middle[0]:.0f}, y={middle[1]:.0f}" in text

    nothing = trace_stroke(np.zeros(SHAPE), stroke)
    assert nothing.unsnapped_segments == (0, 1, 2) and not nothing.snapped.any()
    assert np.linalg.norm(nothing.chain[0] - stroke[0]) < 1 and np.linalg.norm(nothing.chain[-1] - stroke[-1]) < 1


def test_cost_is_lowest_on_the_centreline() -> None:
    distance = _line_distance(np.stack([X, Y], -1))
    cost = scissors_cost(_line_coverage(distance, 3.0))
    column = cost[:, 100]
    assert abs(np.argmin(column) + 0.5 - (SLOPE * 100.5 + INTERCEPT)) < 1.0
    assert column.max() == pytest.approx(2.0)  # 1 + centre_weight off the ink


def test_bad_strokes_are_refused() -> None:
    coverage = np.zeros(SHAPE)
    with pytest.raises(ValueError, match="M >= 2"):
        trace_stroke(coverage, np.array([[10.0, 10.0]]))
    with pytest.raises(ValueError, match="wholly outside the 200x200 image"):
        trace_stroke(coverage, np.array([[-10.0, 10.0], [-250.0, 10.0]]))
    with pytest.raises(ValueError, match="prefer"):
        trace_stroke(coverage, np.array([[10.0, 10.0], [20.0, 10.0]]), prefer="left")
    with pytest.raises(ValueError, match="NaN"):
        trace_stroke(coverage, np.array([[10.0, 10.0], [np.nan, 10.0]]))
    with pytest.raises(ValueError, match="coverage must be"):
        trace_stroke(np.zeros((5, 5, 4)), np.array([[1.0, 1.0], [2.0, 2.0]]))


def test_stroke_snaps_onto_a_line_of_the_jostc_arm(testdata: Path) -> None:
    image = read_image(testdata / "lineart/jostc/2-0.png")
    # The lower contour of the sleeve, x in [350, 420], y in [342, 440] (looked at: a
    # single line there, running from lower left to upper right, nothing else nearby).
    # Its true centreline, found independently of the matte and the tracer: per pixel
    # column, the darkness-weighted mean row of the 8-bit grey values.
    grey = image.pixels[342:440, 350:421, 0]
    darkness = np.clip(0.9 - grey, 0.0, None)
    rows = np.arange(342, 440)[:, None] + 0.5
    centre_y = (darkness * rows).sum(0) / darkness.sum(0)
    centre_x = np.arange(350, 421) + 0.5
    assert np.ptp(centre_y) > 40 and np.all(darkness.sum(0) > 0.5)
    fine_x = np.linspace(centre_x[0], centre_x[-1], 2000)
    truth = cKDTree(np.stack([fine_x, np.interp(fine_x, centre_x, centre_y)], 1))

    # A stroke 4 px off that centreline, on the paper side (below the line).
    knots = np.arange(4, 68, 9)
    tangent = np.gradient(np.stack([centre_x, centre_y], 1), axis=0)[knots]
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], 1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal *= np.sign(normal[:, 1:2])  # pointing down, away from the arm
    stroke = np.stack([centre_x[knots], centre_y[knots]], 1) + 4.0 * normal
    assert np.allclose(truth.query(stroke)[0], 4.0, atol=0.3)

    matte = ink_matte(image.pixels, colourspace=image.colourspace, black_point=0.03, white_point=0.9)
    result = trace_stroke(matte[..., 3], stroke)
    _assert_chain_is_well_formed(result, stroke)
    assert result.fully_snapped
    distance = truth.query(result.chain)[0]
    # 0.21 / 0.41 / 0.45 measured, the same for a snap cost of 0.1, 0.3 or 0.5 per px: the
    # snap cost picks the line, the path round each anchor is re-routed along its centre.
    # (Before: one cost for both, and 0.3 took the max to 1.48.)
    assert distance.mean() < 0.26 and np.percentile(distance, 95) < 0.5 and distance.max() < 0.55


# --- doubled lines ----------------------------------------------------------------------------

# A fender drawn twice: two concentric arcs 7 px apart (centre to centre), 2.5 px wide, so
# about 4.5 px of paper shows between them.
FENDER_CENTRE = np.array([100.0, 160.0])
INNER, OUTER = 60.0, 67.0


def _fender() -> np.ndarray:
    radius = np.hypot(X - FENDER_CENTRE[0], Y - FENDER_CENTRE[1])
    return np.maximum(_line_coverage(np.abs(radius - INNER), 2.5), _line_coverage(np.abs(radius - OUTER), 2.5))


def _fender_stroke(seed: int, along: float) -> np.ndarray:
    """A rough stroke over the arc of radius ``along``: 9 points, each 5-8 px to a random side."""
    rng = np.random.default_rng(seed)
    angles = np.linspace(0.35, np.pi - 0.35, 9)
    offsets = rng.uniform(5, 8, len(angles)) * rng.choice([-1, 1], len(angles))
    return FENDER_CENTRE + (along + offsets)[:, None] * np.stack([np.cos(angles), -np.sin(angles)], 1)


def _arc_followed(chain: np.ndarray) -> tuple[str, float]:
    """Which arc the chain lies on ("inner", "outer", or "both": a switch), and its largest
    distance from that arc (from the nearer one, for "both")."""
    radius = np.linalg.norm(chain - FENDER_CENTRE, axis=1)
    to_inner, to_outer = np.abs(radius - INNER), np.abs(radius - OUTER)
    if to_inner.max() <= 1.5:
        return "inner", float(to_inner.max())
    if to_outer.max() <= 1.5:
        return "outer", float(to_outer.max())
    return "both", float(np.minimum(to_inner, to_outer).max())


def test_doubled_line_is_followed_along_one_line_without_crossing_the_paper() -> None:
    # Strokes 5-8 px either side of one arc reach both arcs at every other point; tracing each
    # segment on its own (before) put 20 of these 20 traces on both lines, up to 54 px of
    # each on the paper between them and 7.9 px off either line.
    coverage = _fender()
    for seed in range(20):
        along = INNER if seed % 2 == 0 else OUTER
        result = trace_stroke(coverage, _fender_stroke(seed, along))
        _assert_chain_is_well_formed(result, _fender_stroke(seed, along))
        line, off = _arc_followed(result.chain)
        assert line == ("inner" if along == INNER else "outer"), seed  # the nearest line, all of it
        assert off < 0.75, seed  # 0.5 measured at most: every point on the line, none on the paper


def test_doubled_line_prefer_outer_or_inner_takes_that_line() -> None:
    coverage = _fender()
    for prefer in ("outer", "inner"):
        for seed in range(20):
            stroke = _fender_stroke(seed, INNER if seed % 2 == 0 else OUTER)
            line, off = _arc_followed(trace_stroke(coverage, stroke, prefer=prefer).chain)
            assert line == prefer and off < 0.75, (prefer, seed)  # 0.5 measured at most
    # The same stroke drawn the other way round: outer is still away from the arc's centre.
    line, _ = _arc_followed(trace_stroke(coverage, _fender_stroke(3, OUTER)[::-1], prefer="inner").chain)
    assert line == "inner"


# Two lines drawn round one corner 7 px apart (centre to centre), 2.5 px wide, that touch at
# the corner: the inner one's corner is drawn out to the outer one's (a stroke 3 px wide).
CORNER_OUTER = np.array([[20.0, 60.0], [140.0, 60.0], [140.0, 180.0]])
CORNER_INNER = np.array([[20.0, 67.0], [133.0, 67.0], [133.0, 180.0]])
CORNER_TOUCH = np.array([[133.0, 67.0], [140.0, 60.0]])


def _polyline_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    return np.min([_segment_distance(points, a, b) for a, b in zip(vertices[:-1], vertices[1:])], axis=0)


def _touching_corner() -> np.ndarray:
    grid = np.stack([X, Y], -1)
    return np.maximum.reduce([_line_coverage(_polyline_distance(grid, CORNER_OUTER), 2.5),
                              _line_coverage(_polyline_distance(grid, CORNER_INNER), 2.5),
                              _line_coverage(_polyline_distance(grid, CORNER_TOUCH), 3.0)])


def test_two_lines_touching_at_a_corner_are_not_switched_between() -> None:
    """A stroke over the outer line, its points 5-8 px to alternating sides along the first
    leg (those outside reach only the outer line) and, past the corner, one or two on the
    inner side, where the inner line is nearer: the trace keeps to the outer line round the
    corner. When a path cost only the paper it crosses, all 30 took the inner line past the
    corner, going over where the two touch (no paper); now the jog there costs its turns."""
    coverage = _touching_corner()
    for seed in range(30):
        rng = np.random.default_rng(seed)
        first = rng.uniform(5, 8, 6) * np.where(np.arange(6) % 2 == 0, 1, -1) * rng.choice([-1, 1])
        past = rng.uniform(5, 8, 1 + seed % 2)
        stroke = np.array([(30 + 20 * i, 60 + o) for i, o in enumerate(first)]
                          + [(140 - o, 80 + 20 * i) for i, o in enumerate(past)])
        result = trace_stroke(coverage, stroke)
        _assert_chain_is_well_formed(result, stroke)
        # 1.5 px at most measured (the corner, where the touch thickens the ink); before, 6.5-7.5
        assert _polyline_distance(result.chain, CORNER_OUTER).max() < 2.0, seed


# --- corners and spikes -----------------------------------------------------------------------

def _segment_distance(points: np.ndarray, a, b) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    t = np.clip(((points - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[..., None] * (b - a)), axis=-1)


def _doubles_back(chain: np.ndarray) -> int:
    """The longest out-and-back in a chain: the most steps after which it is back beside
    (within one pixel of) where it was."""
    longest = 0
    for i in range(len(chain)):
        later = np.nonzero(np.abs(chain[i + 3:i + 40] - chain[i]).max(axis=1) <= 1)[0]
        if len(later):
            longest = max(longest, int(later.max()) + 3)
    return longest


def test_out_and_back_spike_at_a_corner_is_cut() -> None:
    # An L corner drawn the way artists draw one: both lines overshoot the corner by 5 px.
    corner = np.array([120.5, 60.5])
    grid = np.stack([X, Y], -1)
    horizontal = _segment_distance(grid, [40.5, 60.5], corner + [5, 0])
    vertical = _segment_distance(grid, corner - [0, 5], [120.5, 160.5])
    coverage = np.maximum(_line_coverage(horizontal, 2.5), _line_coverage(vertical, 2.5))
    # The stroke's corner point on the tip of the horizontal line's overshoot.
    stroke = np.array([[45.0, 64.0], [85.0, 57.0], [125.5, 60.5], [116.0, 110.0], [123.0, 155.0]])
    result = trace_stroke(coverage, stroke)
    _assert_chain_is_well_formed(result, stroke)
    # Before, the path ran out to the tip and back: a 10-step out-and-back, 4 px long.
    assert _doubles_back(result.chain) <= 2  # 2 measured: the corner's own staircase step
    assert len(result.spikes) == 1 and np.linalg.norm(np.subtract(result.spikes[0], corner)) < 6
    on_lines = np.minimum(_segment_distance(result.chain, [40.5, 60.5], corner),
                          _segment_distance(result.chain, corner, [120.5, 160.5]))
    assert on_lines.max() < 1.1  # 1.0 measured: the corner is cut by a pixel, no more
    fit_trace(result.chain, on_kink=pytest.fail)  # fits at the default bound, no kink


def test_stroke_point_on_a_sharp_corner_keeps_the_corner() -> None:
    # A 40-degree V with no overshoot; the stroke's middle point right on its tip.
    tip = np.array([100.5, 40.5])
    left, right = tip + 110 * np.array([-np.sin(0.35), np.cos(0.35)]), tip + 110 * np.array([np.sin(0.35), np.cos(0.35)])
    grid = np.stack([X, Y], -1)
    coverage = np.maximum(_line_coverage(_segment_distance(grid, left, tip), 2.5),
                          _line_coverage(_segment_distance(grid, tip, right), 2.5))
    stroke = np.array([left + [4, -20], tip + (left - tip) * 0.5 + [-5, 0], tip, tip + (right - tip) * 0.5 + [5, 0],
                       right + [-4, -20]])
    result = trace_stroke(coverage, stroke)
    _assert_chain_is_well_formed(result, stroke)
    assert result.fully_snapped
    # Where the legs' ink merges (the last 3 px) the path ran up and back the same pixels
    # (before: a 5-step out-and-back, which no smooth curve follows); that part is cut.
    assert _doubles_back(result.chain) == 0
    assert np.linalg.norm(result.chain - tip, axis=1).min() < 2.5  # 2.0 measured: the tip is kept
    on_lines = np.minimum(_segment_distance(result.chain, left, tip), _segment_distance(result.chain, tip, right))
    assert on_lines.mean() < 0.3 and on_lines.max() < 0.8  # 0.24 / 0.69 measured
    fit_trace(result.chain, on_kink=pytest.fail)  # fits at the default bound, no kink


# --- the image's edges ------------------------------------------------------------------------

def test_clip_stroke_gives_the_parts_inside_and_outside() -> None:
    inside, outside = clip_stroke(np.array([[-10.0, 50.0], [50.0, 50.0], [250.0, 50.0]]), SHAPE)
    assert len(inside) == 1 and len(outside) == 2
    assert inside[0][0] == pytest.approx(10 / 60) and inside[0][1] == pytest.approx(1.75, abs=1e-5)
    assert outside[0] == (0.0, pytest.approx(10 / 60)) and outside[1][1] == 2.0
    # Out and back in: two parts inside; a closed stroke round the corner (0, 0) one, through point 0.
    inside, outside = clip_stroke(np.array([[10.0, 10.0], [10.0, -10.0], [30.0, -10.0], [30.0, 10.0]]), SHAPE)
    assert [tuple(np.round(r, 3)) for r in inside] == [(0.0, 0.5), (2.5, 3.0)]
    inside, outside = clip_stroke(np.array([[-20.0, -20.0], [20.0, -20.0], [20.0, 20.0], [-20.0, 20.0]]), SHAPE,
                                  closed=True)
    assert len(inside) == 1 and inside[0] == (pytest.approx(1.5), pytest.approx(2.5, abs=1e-5))
    assert len(outside) == 1 and outside[0][0] == pytest.approx(2.5, abs=1e-5) and outside[0][1] == pytest.approx(5.5)


def test_stroke_leaving_the_image_is_traced_inside_it_and_reported() -> None:
    # A character cropped by the frame: the line runs off the right edge, and so does the stroke.
    coverage = _line_coverage(_line_distance(np.stack([X, Y], -1)), 3.0)
    xs = np.array([120.0, 160.0, 215.0, 240.0])
    stroke = np.stack([xs, SLOPE * xs + INTERCEPT], 1) + np.array([4.0, -5.0, 6.0, 3.0])[:, None] * NORMAL
    result = trace_stroke(coverage, stroke)
    assert result.clipped and result.fully_snapped
    assert result.chain[:, 0].max() > SHAPE[1] - 2 and result.chain.max() < SHAPE[1]  # up to the edge
    distance = _line_distance(result.chain)
    assert distance.mean() < 0.3 and distance.max() < 0.6  # 0.24 / 0.46 measured
    ((text, where),) = trace_warnings(result, stroke, shape=SHAPE)
    assert "runs out of the 200x200 image at x=200" in text and "stroke points 1-3 lie outside" in text
    assert where[0] == pytest.approx(200.0, abs=1e-3)

    # A closed stroke round a circle cut by the top edge is traced open over what is visible.
    centre, radius = np.array([100.0, 30.0]), 45.0
    circle = _line_coverage(np.abs(np.hypot(X - centre[0], Y - centre[1]) - radius), 2.5)
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    loop = centre + (radius + 4.0) * np.stack([np.cos(angles), np.sin(angles)], 1)
    result = trace_stroke(circle, loop, closed=True)
    assert not result.closed and result.clipped
    assert result.chain[:, 1].min() < 3.5 and np.abs(np.hypot(*(result.chain - centre).T) - radius).max() < 0.8
    messages = [text for text, _ in trace_warnings(result, loop, closed=True, shape=SHAPE)]
    assert any("leaves the 200x200 image" in m for m in messages) and any("cut open" in m for m in messages)


def test_closed_stroke_is_traced_as_a_loop() -> None:
    centre, radius = np.array([100.0, 100.0]), 60.0
    coverage = _line_coverage(np.abs(np.hypot(X - centre[0], Y - centre[1]) - radius), 2.5)
    angles = np.linspace(0, 2 * np.pi, 14, endpoint=False)
    offsets = np.random.default_rng(2).uniform(5, 8, 14) * np.random.default_rng(3).choice([-1, 1], 14)
    stroke = centre + (radius + offsets)[:, None] * np.stack([np.cos(angles), np.sin(angles)], 1)
    result = trace_stroke(coverage, stroke, closed=True)
    assert result.closed and result.fully_snapped and not result.outside
    looped = np.vstack([result.chain, result.chain[:1]])
    steps = np.abs(np.diff(looped, axis=0))
    assert steps.max() <= 1 and np.all(steps.sum(axis=1) > 0)  # 8-connected round the loop, no repeat
    distance = np.abs(np.linalg.norm(result.chain - centre, axis=1) - radius)
    assert distance.mean() < 0.3 and distance.max() < 0.6  # 0.22 / 0.50 measured
    swept = np.unwrap(np.arctan2(result.chain[:, 1] - centre[1], result.chain[:, 0] - centre[0]))
    assert abs(abs(swept[-1] - swept[0]) - 2 * np.pi) < 0.1  # once round


# --- the node ---------------------------------------------------------------------------------

class _Context:
    """What the engine hands the trace node's compute, for one frame."""

    node_path, frame, resolution = "/Graph/Trace", 1.0, (SHAPE[1], SHAPE[0])

    def __init__(self, ink: Path, stage, out: Path, **params):
        self.inputs, self._stage, self._out, self.messages = {"ink": [ink]}, stage, out, []
        self.params = {p.name: p.default for p in TraceNode.params}
        self.params.update(strokes="/Markers/Strokes", **params)

    def stage(self):
        return self._stage

    def output(self, name: str) -> Path:
        return self._out / f"{name}.usda"

    def warn(self, text: str, where=None, subject=None) -> None:
        assert where is not None and len(where) == 2  # every warning says where, in image space
        self.messages.append(f"stroke {subject!r}: {text}")


def _stroke(stage, name: str, xy, *, closed: bool = False, prefer: str | None = None) -> None:
    curves = UsdGeom.BasisCurves.Define(stage, f"/Markers/Strokes/{name}")
    curves.CreateTypeAttr("linear")
    curves.CreateWrapAttr("periodic" if closed else "nonperiodic")
    curves.CreatePointsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(float(x), float(y), 0.0) for x, y in xy]), 1.0)
    curves.CreateCurveVertexCountsAttr().Set(Vt.IntArray([len(xy)]), 1.0)
    if prefer is not None:
        curves.GetPrim().CreateAttribute("celtex:prefer", Sdf.ValueTypeNames.Token).Set(prefer)


def test_trace_node_reports_clipped_and_inkless_strokes_and_honours_prefer(tmp_path: Path) -> None:
    coverage = _fender()
    ink = tmp_path / "ink.exr"
    write_exr(ink, np.concatenate([np.zeros(SHAPE + (3,)), coverage[..., None]], axis=2).astype(np.float32),
              ["R", "G", "B", "A"])
    stage = Usd.Stage.CreateInMemory()
    _stroke(stage, "fender", _fender_stroke(3, OUTER), prefer="inner")
    _stroke(stage, "cropped", np.array([[150.0, 120.0], [185.0, 110.0], [230.0, 100.0]]))  # leaves at x=200
    _stroke(stage, "loop", np.array([[15.0, 15.0]]) + 25 * np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]),
            closed=True)  # no ink round it, and cut open by the image's top-left corner
    ctx = _Context(ink, stage, tmp_path)
    TraceNode().compute(ctx)

    traces = read_traces(Usd.Stage.Open(str(tmp_path / "traces.usda")))
    chain, closed = traces["fender"]
    assert not closed and _arc_followed(chain) == ("inner", pytest.approx(0.5, abs=0.25))  # the stroke's own prefer
    assert traces["cropped"][0][:, 0].max() < SHAPE[1] and not traces["loop"][1]
    by_stroke = {m.split(":")[0]: m for m in ctx.messages}
    assert "runs out of the 200x200 image at x=200" in by_stroke["stroke 'cropped'"]
    loop_messages = [m for m in ctx.messages if m.startswith("stroke 'loop'")]
    assert any("no ink near stroke points" in m and "kept as drawn" in m for m in loop_messages)
    assert any("cut open" in m for m in loop_messages)

    # A bad prefer is an error naming the stroke and the attribute.
    _stroke(stage, "fender", _fender_stroke(3, OUTER), prefer="left")
    with pytest.raises(BadInput, match="stroke /Markers/Strokes/fender: celtex:prefer is 'left'"):
        TraceNode().compute(_Context(ink, stage, tmp_path))
