"""The trace's costs, each against its definition (paper §4.4; nodes/trace.py): the scissors
cost image, the snap candidates and their costs, the band graph's edge weights, the band
itself, the paper a path crosses, how far a path turns, what passing a stroke point by
costs, and the choice of one line per stroke point (Viterbi, passes included), against a
brute-force search. tests/test_trace.py checks the traces they make."""

import itertools

import numpy as np
import pytest
from scipy import ndimage

from celtex.nodes.trace import (
    ANCHOR_DISTANCE_COST, PAPER_CROSSING_COST, PAPER_STRETCH_COST, SNAP_DISTANCE_COST, TURNING_COST, _band_graph, _choose,
    _lateral_ranks, _pass_paths, _polyline_band, _Segment, _segment_band, _segment_paths, path_turning, scissors_cost,
    simplify_path, snap_candidates,
)


def test_scissors_cost_is_one_less_the_blurred_coverage_plus_the_centre_term():
    """``1 − clip(G_σ * clip(a)) + w / (1 + d)``, d the distance from an ink pixel (a ≥ 0.5)
    to the nearest paper pixel, 0 on paper; checked by hand without the blur."""
    coverage = np.zeros((15, 15))
    coverage[5:10, 5:10] = 1.0  # a 5 x 5 block of ink
    coverage[2, 2], coverage[2, 12] = 0.5, 0.49  # just ink, just paper
    coverage[12, 2], coverage[12, 12] = 1.7, -0.3  # out of range: clipped
    cost = scissors_cost(coverage, blur_sigma=0.0)
    expected = {(7, 7): 0.25, (6, 7): 1 / 3, (5, 7): 0.5, (0, 0): 2.0, (2, 2): 1.0, (2, 12): 1.51,
                (12, 2): 0.5, (12, 12): 2.0}
    for pixel, value in expected.items():
        assert cost[pixel] == pytest.approx(value), pixel
    assert scissors_cost(coverage, blur_sigma=0.0, centre_weight=2.0)[7, 7] == pytest.approx(0.5)
    blurred = ndimage.gaussian_filter(np.clip(coverage, 0.0, 1.0), 1.5)
    depth = ndimage.distance_transform_edt(coverage >= 0.5)
    np.testing.assert_allclose(scissors_cost(coverage, blur_sigma=1.5, centre_weight=0.7),
                               1.0 - np.clip(blurred, 0.0, 1.0) + 0.7 / (1.0 + depth), atol=1e-12)
    with pytest.raises(ValueError, match="NaN or infinite"):
        scissors_cost(np.where(coverage > 1, np.nan, coverage))
    for shape in (5, (5, 5, 4)):
        with pytest.raises(ValueError, match=r"\(height, width\)"):
            scissors_cost(np.zeros(shape))


# Two lines of ink 3 px wide, centres at y = 40.5 and y = 48.5, from x = 10 to x = 90: a doubled line.
DOUBLED = np.zeros((100, 100))
DOUBLED[39:42, 10:90] = DOUBLED[47:50, 10:90] = 1.0


def _snap(point, radius, **kw):
    return snap_candidates(np.asarray(point, float), scissors_cost(DOUBLED), DOUBLED >= 0.5, radius, **kw)


def test_snap_candidates_are_each_line_s_centre_nearest_the_point_costed_by_distance_to_its_edge():
    """Between the lines, 3 px from one centre and 5 px from the other: each line offers its
    centre pixel beside the point, at SNAP_DISTANCE_COST per px to the line's edge (the
    centre less 1 px), nearest first."""
    assert SNAP_DISTANCE_COST == 0.3 and ANCHOR_DISTANCE_COST == 0.3
    assert _snap([50.5, 43.5], 10.0) == [(40, 50, pytest.approx(0.3 * 2)), (48, 50, pytest.approx(0.3 * 4))]
    assert _snap([50.5, 43.5], 10.0, limit=1) == [(40, 50, pytest.approx(0.6))]
    # the search disc: 4 px reaches the far line's edge row (y = 47.5), 3.9 px does not
    assert _snap([50.5, 43.5], 4.0) == [(40, 50, pytest.approx(0.6)), (47, 50, pytest.approx(0.9))]
    assert _snap([50.5, 43.5], 3.9) == [(40, 50, pytest.approx(0.6))]
    # 2 px: only the near line's edge row, 1 px to pay; on that edge row: the centre, nothing to pay
    assert _snap([50.5, 43.5], 2.0) == [(41, 50, pytest.approx(0.3))]
    assert _snap([50.5, 41.5], 2.0) == [(40, 50, 0.0)]
    assert _snap([50.5, 40.7], 10.0)[0] == (40, 50, 0.0)  # inside the line: nothing to pay, never less
    assert _snap([50.5, 5.5], 10.0) == []  # no ink within reach


def test_snap_search_stretched_by_reach_finds_a_line_beyond_the_disc():
    """15 px from the near line: beyond a 10 px disc, within 10 px of the segment to ``reach``."""
    assert _snap([50.5, 25.5], 10.0) == []
    assert _snap([50.5, 25.5], 10.0, reach=np.array([50.5, 30.5])) == [(40, 50, pytest.approx(0.3 * 14))]


def test_snap_at_a_stroke_end_takes_the_pixels_across_the_stroke():
    """A stroke ending 6 px past the lines' end (x = 89.5): across the stroke's direction
    there is no ink, so the anchor is the line's last pixel, not the darker one 1 px back."""
    assert _snap([95.5, 40.5], 10.0)[0][:2] == (40, 88)
    ends = _snap([95.5, 40.5], 10.0, across_from=np.array([1.0, 0.0]))
    assert [c[:2] for c in ends] == [(40, 89), (47, 89)]
    assert ends[0][2] == pytest.approx(0.3 * 5)


def test_snap_at_a_stroke_end_on_a_line_s_end_takes_the_pixels_within_1_px_across():
    """A stroke ending on the lines' last column (x = 89.5), across the stroke's direction
    along x (or, the drawing turned, along y): pixels 1 px either side count, so the anchor
    is the cheaper pixel 1 px back (col 88), as without the restriction."""
    across = _snap([89.5, 44.5], 10.0, across_from=np.array([1.0, 0.0]))
    assert [c[:2] for c in across] == [(40, 88), (48, 88)]
    turned = DOUBLED.T.copy()
    down = snap_candidates(np.array([44.5, 89.5]), scissors_cost(turned), turned >= 0.5, 10.0,
                           across_from=np.array([0.0, 1.0]))
    assert [c[:2] for c in down] == [(88, 40), (88, 48)]
    # 1 px past the last column: only that column is within 1 px across
    past = _snap([90.5, 44.5], 10.0, across_from=np.array([1.0, 0.0]))
    assert [c[:2] for c in past] == [(41, 89), (47, 89)]
    past = snap_candidates(np.array([44.5, 90.5]), scissors_cost(turned), turned >= 0.5, 10.0,
                           across_from=np.array([0.0, 1.0]))
    assert [c[:2] for c in past] == [(89, 41), (89, 47)]


def test_snap_gives_one_candidate_per_line_and_keeps_two_minima_3_px_apart_on_one_piece():
    """Midway between two pixel centres the tied pixels of a line are one candidate; two
    1-px lines joined within the search disc (one piece of ink) offer one each when 3 px
    apart, one between them when 2 px apart: minima of a piece closer than 3 px are one."""
    tied = _snap([50.0, 43.5], 10.0)
    assert [c[:2] for c in tied] == [(40, 49), (48, 49)]
    for gap, y, expected in ((3, 42.0, [(40, 50), (43, 50)]), (2, 41.5, [(40, 50)])):
        joined = np.zeros((100, 100))
        joined[40, 10:90] = joined[40 + gap, 10:90] = 1.0
        joined[40:41 + gap, 44] = 1.0  # 6.5 px from the point
        found = snap_candidates(np.array([50.5, y]), scissors_cost(joined), joined >= 0.5, 10.0)
        assert [c[:2] for c in found] == expected, gap
    bridged = DOUBLED.copy()  # the doubled line joined within the disc: one piece, its two minima 8 px apart
    bridged[39:50, 43] = 1.0
    found = snap_candidates(np.array([50.5, 43.5]), scissors_cost(bridged), bridged >= 0.5, 10.0)
    assert found == [(40, 50, pytest.approx(0.6)), (48, 50, pytest.approx(1.2))]
    # cheapest first, whatever the order of their rows and columns: the drawing turned
    turned = DOUBLED.T.copy()
    found = snap_candidates(np.array([46.5, 50.5]), scissors_cost(turned), turned >= 0.5, 10.0)
    assert found == [(50, 48, pytest.approx(0.3)), (50, 40, pytest.approx(1.5))]


def test_band_graph_links_8_neighbours_in_the_band_by_step_length_times_mean_cost():
    rng = np.random.default_rng(3)
    cost = rng.uniform(0.1, 2.0, size=(5, 6))
    band = rng.uniform(size=(5, 6)) < 0.7
    graph, index, rows, cols = _band_graph(cost, band)
    assert graph.shape == (band.sum(), band.sum())
    np.testing.assert_array_equal(index[rows, cols], np.arange(band.sum()))
    assert np.all(index[~band] == -1)
    dense = graph.toarray()
    dense = dense + dense.T  # stored once per edge, either way round
    expected = np.zeros_like(dense)
    for (r1, c1), (r2, c2) in itertools.combinations(zip(rows, cols), 2):
        step = np.hypot(r2 - r1, c2 - c1)
        if step < 1.5:
            expected[index[r1, c1], index[r2, c2]] = expected[index[r2, c2], index[r1, c1]] = \
                step * 0.5 * (cost[r1, c1] + cost[r2, c2])
    np.testing.assert_allclose(dense, expected, atol=1e-12)


@pytest.mark.parametrize("p0, p1, radius", [((10.2, 7.7), (16.9, 12.1), 2.5), ((1.0, 1.0), (3.0, 18.5), 3.0),
                                            ((18.5, 4.5), (18.5, 4.5), 2.0)], ids=["inside", "at-the-edge", "a-point"])
def test_segment_band_is_the_pixels_whose_centres_lie_within_the_radius_of_the_segment(p0, p1, radius):
    shape = (20, 20)
    p0, p1 = np.array(p0), np.array(p1)
    rows, cols, mask = _segment_band(shape, p0, p1, radius)
    inside = np.zeros(shape, dtype=bool)
    inside[rows, cols] = mask
    r, c = np.mgrid[0:20, 0:20]
    centres = np.stack([c + 0.5, r + 0.5], axis=-1)
    d = p1 - p0
    t = np.clip(((centres - p0) @ d) / max(d @ d, 1e-300), 0.0, 1.0)
    expected = np.linalg.norm(centres - (p0 + t[..., None] * d), axis=-1) <= radius
    np.testing.assert_array_equal(inside, expected)


def test_polyline_band_is_the_pixels_within_the_radius_of_any_of_its_segments():
    shape = (30, 30)
    points = np.array([[3.2, 4.1], [15.5, 20.7], [26.0, 6.3]])
    rows, cols, mask = _polyline_band(shape, points, 2.5)
    inside = np.zeros(shape, dtype=bool)
    inside[rows, cols] = mask
    r, c = np.mgrid[0:30, 0:30]
    centres = np.stack([c + 0.5, r + 0.5], axis=-1)
    near = []
    for a, b in zip(points[:-1], points[1:]):
        t = np.clip(((centres - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        near.append(np.linalg.norm(centres - (a + t[..., None] * (b - a)), axis=-1) <= 2.5)
    np.testing.assert_array_equal(inside, near[0] | near[1])
    assert inside[20, 15] and not inside[12, 15]  # on the bend; in the V between the legs


# --- how far a path turns ----------------------------------------------------------------

def _digital_line(slope: float, length: int = 60) -> np.ndarray:
    """An 8-connected run of pixels (rows, cols) along a line of ``slope`` (rows per column)."""
    steps = np.arange(length)
    return np.stack([np.rint(slope * steps), steps], 1) if abs(slope) <= 1 else np.stack([steps, np.rint(steps / slope)], 1)


def test_simplify_path_keeps_the_corners_farther_than_the_tolerance_from_a_chord():
    for slope in (0.0, 0.4, 1.0, -2.5):  # a digital straight line is within 1 px of its chord
        assert simplify_path(_digital_line(slope), 1.0).tolist() == [0, 59]
    corner = np.concatenate([np.stack([np.zeros(20), np.arange(20)], 1), np.stack([np.arange(1, 15), np.full(14, 19)], 1)])
    assert simplify_path(corner, 1.0).tolist() == [0, 19, 33]  # the corner pixel kept
    back = np.concatenate([_digital_line(0.0, 10), _digital_line(0.0, 10)[-2::-1]])
    assert simplify_path(back, 1.0).tolist() == [0, 9, 18]  # the tip of an out-and-back: 9 px from the chord of length 0
    bump = np.stack([np.array([0, 0, 0, 1.2, 0, 0]), np.arange(6.0)], 1)
    assert simplify_path(bump, 1.0).tolist() == [0, 3, 5] and simplify_path(bump, 1.3).tolist() == [0, 5]


def test_path_turning_is_the_summed_turn_of_the_path_s_corners():
    assert path_turning(_digital_line(0.4)) == 0.0 and path_turning(_digital_line(-2.5)) == 0.0
    corner = np.concatenate([np.stack([np.zeros(20), np.arange(20)], 1), np.stack([np.arange(1, 15), np.full(14, 19)], 1)])
    assert path_turning(corner) == pytest.approx(np.pi / 2)
    assert path_turning(corner[::-1]) == pytest.approx(np.pi / 2)  # either way round: the turn's size
    back = np.concatenate([_digital_line(0.0, 10), _digital_line(0.0, 10)[-2::-1]])
    assert path_turning(back) == pytest.approx(np.pi)
    # a jog from one of two parallel lines to the other, 6 px over at 45 degrees: two turns of 45
    jog = np.concatenate([np.stack([np.zeros(15), np.arange(15)], 1), np.stack([np.arange(1, 7), np.arange(15, 21)], 1),
                          np.stack([np.full(15, 6), np.arange(21, 36)], 1)])
    assert path_turning(jog) == pytest.approx(np.pi / 2)
    assert path_turning(jog, tolerance=10.0) == 0.0  # within 10 px of its chord
    arc = np.linspace(0.0, np.pi / 2, 400)  # a quarter circle of radius 40, at pixel centres
    pixels = np.unique(np.floor(np.stack([40 * np.sin(arc), 40 * np.cos(arc)], 1)), axis=0)
    pixels = pixels[np.argsort(np.arctan2(pixels[:, 0], pixels[:, 1]))]
    assert 1.1 < path_turning(pixels) < np.pi / 2  # 1.29 measured: less the end chords' half angles
    assert path_turning(corner[:2]) == 0.0 and path_turning(corner[:1]) == 0.0


def test_a_path_s_turning_is_measured_with_its_paper():
    """On a doubled line, the path along one line turns by nothing; the one over to the other
    line (across the paper between) by its two corners."""
    cost, ink = scissors_cost(DOUBLED), DOUBLED >= 0.5
    segment = _segment_paths(cost, ink, np.array([30.5, 44.5]), np.array([70.5, 44.5]),
                             [(40, 30, 0.0)], [(40, 70, 0.0), (48, 70, 0.0)], 12.0, 0.25)
    assert segment.turning[0, 0] == 0.0
    assert segment.crossing[0, 1] > 0 and 0.5 < segment.turning[0, 1] < np.pi
    np.testing.assert_allclose(segment.cost, segment.crossing + TURNING_COST * segment.turning)
    unturned = _segment_paths(cost, ink, np.array([30.5, 44.5]), np.array([70.5, 44.5]),
                              [(40, 30, 0.0)], [(40, 70, 0.0), (48, 70, 0.0)], 12.0, 0.25, turns=False)
    assert unturned.turning is None  # with ``prefer``: the paths' turns cost nothing
    np.testing.assert_array_equal(unturned.cost, segment.crossing)


# --- passing a stroke point by -----------------------------------------------------------

def test_passing_a_stroke_point_costs_its_distance_from_the_path_less_1_px():
    """From the near line at x = 20 to it at x = 80, past a point 3 px off it (y = 43.5; the
    line's centre row is 40): SNAP_DISTANCE_COST per px beyond 1; a point farther than the
    snap radius cannot be passed; a point kept as drawn has no path to pass on."""
    cost, ink = scissors_cost(DOUBLED), DOUBLED >= 0.5
    start, end = np.array([20.5, 40.5]), np.array([80.5, 40.5])

    def passing(via, snap_radius=10.0, starts=((40, 20, 0.0),)):
        return _pass_paths(cost, ink, start, np.array(via), end, list(starts), [(40, 80, 0.0)], 12.0, 0.25, snap_radius)

    near = passing([50.5, 43.5])
    path = near.paths[0, 0]
    assert np.all(path[:, 0] == 40) and len(path) == 61  # along the line
    assert near.passed[0, 0] == pytest.approx(SNAP_DISTANCE_COST * 2.0)
    assert near.cost[0, 0] == pytest.approx(SNAP_DISTANCE_COST * 2.0)  # no paper, no turn
    assert not near.drawn.any()
    assert passing([50.5, 40.5]).passed[0, 0] == 0.0  # on the line: nothing to pay
    assert passing([50.5, 34.5], snap_radius=6.0).passed[0, 0] == pytest.approx(SNAP_DISTANCE_COST * 5.0)
    assert passing([50.5, 34.5], snap_radius=5.9).passed[0, 0] == np.inf
    unsnapped = passing([50.5, 43.5], starts=(None,))
    assert unsnapped.paths == {} and unsnapped.cost[0, 0] == np.inf


# One line of ink along y = 40.5 with a 3 px gap at x = 50..52 (and a second at x = 60..62).
GAPPED = np.zeros((100, 100))
GAPPED[39:42, 10:90] = 1.0
GAPPED[39:42, 50:53] = 0.0
TWO_GAPS = GAPPED.copy()
TWO_GAPS[39:42, 60:63] = 0.0


def _gap_segment(ends, max_gap_fraction=0.25, *, coverage=GAPPED, start=30, end=70):
    """The paths along the line from column ``start`` to candidates ``ends`` (the drawn
    segment from the centre of pixel (40, start) to that of (40, end))."""
    return _segment_paths(scissors_cost(coverage), coverage >= 0.5, np.array([start + 0.5, 40.5]),
                          np.array([end + 0.5, 40.5]), [(40, start, 0.0)], ends, 12.0, max_gap_fraction)


def test_a_path_across_a_gap_costs_the_paper_it_crosses_and_one_stretch_per_gap():
    segment = _gap_segment([(40, 70, 0.0)])
    path = segment.paths[0, 0]
    assert len(path) == 41 and np.all(path[:, 0] == 40) and not segment.drawn[0, 0]  # straight along the line
    assert segment.crossing[0, 0] == PAPER_CROSSING_COST * 3 + PAPER_STRETCH_COST * 1 == 16.0
    two = _gap_segment([(40, 70, 0.0)], coverage=TWO_GAPS)
    assert not two.drawn[0, 0] and two.crossing[0, 0] == PAPER_CROSSING_COST * 6 + PAPER_STRETCH_COST * 2 == 32.0
    # from the last ink pixel before the gap: still one stretch
    edge = _gap_segment([(40, 58, 0.0)], 0.5, start=49)
    assert not edge.drawn[0, 0] and edge.crossing[0, 0] == 16.0
    # 3 px of 12 off the ink is the 25 % allowed, not more: kept
    limit = _gap_segment([(40, 55, 0.0)], 0.25, start=44)
    assert len(limit.paths[0, 0]) == 12 and not limit.drawn[0, 0] and limit.crossing[0, 0] == 16.0


@pytest.mark.parametrize("why", ["no-ink-at-the-end", "gap-over-the-fraction"])
def test_a_segment_kept_as_drawn_costs_all_its_pixels_as_paper(why):
    segment = _gap_segment([None]) if why == "no-ink-at-the-end" else _gap_segment([(40, 70, 0.0)], 0.05)
    path = segment.paths[0, 0]  # 3 px of 41 off the ink is over 5 %
    assert segment.drawn[0, 0] and len(path) == 41
    np.testing.assert_array_equal(path, np.stack([np.full(41, 40), np.arange(30, 71)], axis=1))
    assert segment.crossing[0, 0] == PAPER_CROSSING_COST * 41 + PAPER_STRETCH_COST == 92.0


def _random_links(rng, sizes, *, step=2):
    """Transitions with random costs between points ``step`` apart (a pass where 2: its
    passed-point cost random too, some passes impossible)."""
    links = []
    for a, b in zip(sizes[:-step], sizes[step:]):
        crossing = rng.uniform(0, 20, size=(a, b))
        turning = rng.uniform(0, 3, size=(a, b))
        passed = np.where(rng.uniform(size=(a, b)) < 0.3, np.inf, rng.uniform(0, 3, size=(a, b))) if step == 2 else None
        links.append(_Segment({}, crossing, np.zeros((a, b), dtype=bool), turning, passed))
    return links


def test_the_line_choice_is_the_cheapest_over_the_whole_stroke():
    """Viterbi against every combination, on random costs of 1-3 candidates per stroke point:
    without passes, one candidate per point; with them, any interior point may instead be
    passed by (-1), never two in a row, the paths then from the point before to the one after."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        sizes = rng.integers(1, 4, size=6)
        unary = [rng.uniform(0, 5, size=n) for n in sizes]
        segments = _random_links(rng, sizes, step=1)
        passes = _random_links(rng, sizes, step=2)

        def total(choice):
            anchored = [i for i, c in enumerate(choice) if c >= 0]
            links = [(segments if j == i + 1 else passes)[i].cost[choice[i], choice[j]]
                     for i, j in zip(anchored[:-1], anchored[1:])]
            return sum(unary[i][choice[i]] for i in anchored) + sum(links)

        anchored_only = [c for c in itertools.product(*[range(n) for n in sizes])]
        choice, cost = _choose(unary, segments)
        assert len(choice) == 6 and all(0 <= c < n for c, n in zip(choice, sizes))
        assert cost == pytest.approx(total(choice), abs=1e-12)
        assert cost == pytest.approx(min(total(c) for c in anchored_only), abs=1e-12)
        passed_by = [c for c in itertools.product(*[range(n) if i in (0, 5) else range(-1, n) for i, n in enumerate(sizes)])
                     if not any(a < 0 and b < 0 for a, b in zip(c[:-1], c[1:]))]
        choice, cost = _choose(unary, segments, passes)
        assert choice[0] >= 0 and choice[-1] >= 0 and not any(a < 0 and b < 0 for a, b in zip(choice[:-1], choice[1:]))
        assert cost == pytest.approx(total(choice), abs=1e-12)
        assert cost == pytest.approx(min(total(c) for c in passed_by), abs=1e-12)


def test_the_line_choice_anchors_rather_than_passes_at_equal_cost():
    """A pass costing exactly the anchored way round is not taken; a hair cheaper, it is."""
    unary = [np.zeros(1), np.array([1.0]), np.zeros(1)]
    segments = [_Segment({}, np.array([[2.0]]), np.zeros((1, 1), dtype=bool)) for _ in range(2)]
    for passed, expected in ((5.0, [0, 0, 0]), (5.0 - 1e-9, [0, -1, 0])):
        passes = [_Segment({}, np.zeros((1, 1)), np.zeros((1, 1), dtype=bool), np.zeros((1, 1)), np.array([[passed]]))]
        assert _choose(unary, segments, passes) == (expected, pytest.approx(5.0))


def test_a_path_s_cost_is_its_paper_its_turning_and_the_point_it_passes():
    crossing, turning, passed = np.array([[12.0, 0.0]]), np.array([[0.5, np.pi]]), np.array([[0.3, np.inf]])
    drawn = np.zeros((1, 2), dtype=bool)
    np.testing.assert_array_equal(_Segment({}, crossing, drawn).cost, crossing)
    np.testing.assert_allclose(_Segment({}, crossing, drawn, turning).cost, crossing + TURNING_COST * turning)
    np.testing.assert_allclose(_Segment({}, crossing, drawn, turning, passed).cost,
                               [[12.0 + TURNING_COST * 0.5 + 0.3, np.inf]])


def test_lateral_ranks_order_the_candidates_across_the_stroke():
    """Rank 0 is the candidate farthest against ``normal``: rows 40, 48, 44 across a
    downward normal rank 0, 2, 1, and the other way round 2, 0, 1; a point kept as drawn
    (no candidate) has rank 0."""
    found = [(40, 50, 0.0), (48, 50, 1.0), (44, 50, 0.5)]
    point = np.array([50.5, 43.5])
    np.testing.assert_array_equal(_lateral_ranks(found, point, np.array([0.0, 1.0])), [0, 2, 1])
    np.testing.assert_array_equal(_lateral_ranks(found, point, np.array([0.0, -1.0])), [2, 0, 1])
    np.testing.assert_array_equal(_lateral_ranks([None], point, np.array([0.0, 1.0])), [0])


def test_the_band_widens_to_hold_candidates_beyond_its_radius():
    """Candidates 4 px off the drawn segment, the band radius 3 px (a search stretched by
    ``prefer`` reaches that far): the path still runs along their line, not kept as drawn."""
    segment = _segment_paths(scissors_cost(DOUBLED), DOUBLED >= 0.5, np.array([30.5, 44.5]), np.array([70.5, 44.5]),
                             [(48, 30, 0.0)], [(48, 70, 0.0)], 3.0, 0.25)
    path = segment.paths[0, 0]
    assert not segment.drawn[0, 0] and segment.crossing[0, 0] == 0.0
    assert len(path) == 41 and np.all(path[:, 0] == 48)
