"""Trace: rough strokes snap onto ink centrelines (synthetic and real line art)."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from celtex.nodes.imageio import read_image
from celtex.nodes.scan import ink_matte
from celtex.nodes.trace import scissors_cost, trace_stroke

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
    assert np.linalg.norm(chain[0] - stroke[0]) < 8 and np.linalg.norm(chain[-1] - stroke[-1]) < 8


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
    assert _line_distance(result.chain).mean() < 0.75  # 0.24 measured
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
    assert distance.mean() < 0.75 and distance.max() < 1.5  # 0.22 / 0.52 measured
    swept = np.unwrap(np.arctan2(-(result.chain[:, 1] - centre[1]), result.chain[:, 0] - centre[0]))
    assert np.all(np.diff(swept) >= -1e-9)  # the chain runs along the arc, start to end, no doubling back


def test_thick_line_is_traced_along_its_middle() -> None:
    coverage = _line_coverage(_line_distance(np.stack([X, Y], -1)), 9.0)
    xs = np.linspace(20, 180, 5)
    stroke = np.stack([xs, SLOPE * xs + INTERCEPT], 1) + 5.0 * NORMAL
    result = trace_stroke(coverage, stroke)
    assert result.fully_snapped
    assert _line_distance(result.chain).mean() < 0.75  # 0.41 measured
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
    assert _line_distance(result.chain[result.snapped]).mean() < 0.75
    tail = result.chain[~result.snapped]
    joint = result.chain[result.snapped][-1]  # stroke point 1, snapped onto the line
    drawn = np.vstack([np.linspace(joint, stroke[2], 500), np.linspace(stroke[2], stroke[3], 500)])
    assert cKDTree(drawn).query(tail)[0].max() < 1.0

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
    with pytest.raises(ValueError, match=r"stroke points \[1\] lie outside the 200x200 image"):
        trace_stroke(coverage, np.array([[10.0, 10.0], [250.0, 10.0]]))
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
    assert distance.mean() < 0.75 and distance.max() < 1.5  # 0.21 / 0.45 measured
