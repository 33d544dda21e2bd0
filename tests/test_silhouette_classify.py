"""CLASSIFY (paper §4.1, nodes/silhouette.py) on uv-images of a few pixels, written by hand.

Each case sets u, v, id, Z and P pixel by pixel so that the answer follows from §4.1's rules
as the module states them: which boundaries are discontinuities (a different id, or a
colour jump beyond the tolerance that is also a 3-D gap), which pixel is the closer one,
the direction that puts it on the left, and each border kind's confidence in closed form
for parameters linear across the pixels. Then the whole of ``classify`` against a
pixel-by-pixel reading of the same rules, on scenes with curved parameters (where central
and one-sided differences differ), folds, seams, u and v across 0 ≡ 1, models of close
colours, ties in depth and the image's edges. The windowed choice of types along a
contour (``_smoothed_types``) is checked on confidences given directly.

The images are a few dozen pixels: the whole file runs in a fraction of a second, so it
runs first for the silhouette's mutants (mutants/targets.toml).
"""

from __future__ import annotations

import numpy as np
import pytest

from celtex.nodes.curves import BORDER_LABELS as BORDERS  # confidence columns 1 .. 4 (0: the silhouette)
from celtex.nodes.silhouette import UvImageError, _smoothed_types, classify


def _image(ids, u=None, v=None, Z=None, P=None) -> dict:
    """A uv-image from per-pixel arrays (rows, cols); u, v default to 0.5, Z to 1 on the
    model (inf on background), P to the pixel's (col, row, 0) / 100: a flat surface."""
    ids = np.asarray(ids, dtype=np.float64)
    rows, cols = np.mgrid[0:ids.shape[0], 0:ids.shape[1]]

    def full(x, default):
        return np.full(ids.shape, default) if x is None else np.asarray(x, dtype=np.float64)

    if P is None:
        P = np.stack([cols, rows, np.zeros_like(cols)], axis=-1) / 100.0
    return {"u": full(u, 0.5), "v": full(v, 0.5), "id": ids, "Z": np.where(ids > 0, full(Z, 1.0), np.inf),
            "P": np.asarray(P, dtype=np.float64)}


def _edges(edges) -> set[tuple[int, int, int, int]]:
    return set(zip(*(edges[k].tolist() for k in ("tail", "head", "p1", "p2"))))


def _transposed(image: dict) -> dict:
    return {k: np.swapaxes(x, 0, 1) for k, x in image.items()}


# --- the discontinuities (steps 1 and 4) --------------------------------------------------------

def test_one_covered_pixel_is_walked_counter_clockwise_with_it_on_the_left():
    """A pixel covered alone in a 3 x 3 image: four edges between the corners it shares
    with its four neighbours (corner (x, y) is y * 4 + x), each with it as p1 and each
    directed so that it lies on the walker's left (y down): down its left side, right along
    its bottom, up its right side, left along its top."""
    ids = np.zeros((3, 3))
    ids[1, 1] = 1
    edges = classify(_image(ids))
    assert _edges(edges) == {(5, 9, 4, 3), (9, 10, 4, 7), (10, 6, 4, 5), (6, 5, 4, 1)}


def test_the_nearer_of_two_models_is_the_closer_pixel_whichever_side_it_is_on():
    """Steps 2–3 by depth: two models side by side, the edge's p1 is the one of smaller Z,
    and the edge turns round with it; so for two models one above the other."""
    for Z, p1, tail_head in (([2.0, 1.0], 1, (1, 4)), ([1.0, 2.0], 0, (4, 1))):
        edges = classify(_image([[1, 2]], Z=[Z]))
        assert _edges(edges) == {(*tail_head, p1, 1 - p1)}
        edges = classify(_image([[1], [2]], Z=[[Z[0]], [Z[1]]]))
        tail, head = (3, 2) if p1 == 1 else (2, 3)  # corners (0, 1) = 2 and (1, 1) = 3 of a 1-wide image
        assert _edges(edges) == {(tail, head, p1, 1 - p1)}


def _jump_row(u_right, *, P_gap=1.0, tolerance=0.25, periodic=(False, False)):
    """Four pixels of one model in a row, u = 0.5 on the left two and ``u_right`` on the
    right two, the right two ``P_gap`` farther along in 3-D (steps of 0.01 elsewhere)."""
    x = np.array([0.0, 0.01, 0.02 + P_gap, 0.03 + P_gap])
    P = np.stack([x, np.zeros(4), np.zeros(4)], axis=-1)[None]
    image = _image(np.ones((1, 4)), u=[[0.5, 0.5, u_right, u_right]], P=P)
    return image, dict(tolerance=tolerance, periodic=periodic)


def test_a_colour_jump_is_an_edge_only_beyond_the_tolerance():
    """Step 4: p1.color ≠ p2.color "within a tolerance": u differing by exactly the
    tolerance (0.25, exact in binary) is the same colour, by more it is an edge; in u or in
    v, across a vertical or a horizontal boundary."""
    for u_right, count in ((0.75, 0), (0.75 + 2 ** -10, 1), (0.25, 0), (0.25 - 2 ** -10, 1)):
        image, options = _jump_row(u_right)
        assert len(classify(image, **options)["tail"]) == count, u_right
        assert len(classify(_transposed(image), **options)["tail"]) == count, u_right
        as_v = dict(image, u=image["v"], v=image["u"])
        assert len(classify(as_v, **options)["tail"]) == count, u_right


def test_a_periodic_parameter_is_compared_modulo_1():
    """A periodic u from 0.9 to 0.05 differs by 0.15 the short way round: no edge with the
    tolerance 0.25, where the same values on a non-periodic u are an edge (0.85 apart); and
    in v likewise."""
    image, options = _jump_row(0.05)
    image["u"][0, :2] = 0.9
    assert len(classify(image, **options)["tail"]) == 1
    assert len(classify(image, **dict(options, periodic=(True, False)))["tail"]) == 0
    assert len(classify(image, **dict(options, periodic=(False, True)))["tail"]) == 1
    as_v = dict(image, u=image["v"], v=image["u"])
    assert len(classify(as_v, **dict(options, periodic=(False, True)))["tail"]) == 0
    assert len(classify(as_v, **dict(options, periodic=(True, False)))["tail"]) == 1


def _gap_row(gap, *, far_step, near_step, beyond_far=True, beyond_near=True, far_id=0, model=1):
    """A row of one model (id ``model``) with a colour jump between pixels 2 (nearer, Z = 1)
    and 3 (farther, Z = 2): 3-D ``gap`` between them, ``near_step`` from 2 to 1 and
    ``far_step`` from 3 to 4. Without ``beyond_far`` pixel 4 is background (or of model
    ``far_id``); without ``beyond_near`` pixels 0 and 1 are."""
    x = np.cumsum([0.0, near_step, near_step, gap, far_step])
    ids = np.full((1, 5), float(model))
    if not beyond_far:
        ids[0, 4] = far_id
    if not beyond_near:
        ids[0, :2] = 0
    P = np.stack([x, np.zeros(5), np.zeros(5)], axis=-1)[None]
    return _image(ids, u=[[0.1, 0.1, 0.1, 0.8, 0.8]], Z=[[1.0, 1.0, 1.0, 2.0, 2.0]], P=P)


def _jump_edges(image, gap_ratio=3.0) -> int:
    """How many edges part two pixels of one model (the colour jump), looked at four ways:
    as it is, transposed, and mirrored (the farther pixel then first)."""
    counts = []
    for picture, along in ((image, 1), (_transposed(image), 0)):
        for view in (picture, {k: np.flip(x, axis=along) for k, x in picture.items()}):
            edges = classify(view, tolerance=0.05, gap_ratio=gap_ratio)
            ids = view["id"].ravel()
            counts.append(int(np.sum(ids[edges["p1"]] == ids[edges["p2"]])))
    assert len(set(counts)) == 1, counts
    return counts[0]


def test_a_colour_jump_inside_a_model_is_an_edge_only_across_a_3d_gap_judged_on_the_farther_side():
    """Step 4 within one model: the jump is a feature where the 3-D gap between the two
    surface points exceeds gap_ratio (3) times the step from the farther pixel to the next
    one beyond it, a seam or a pole where it does not (exactly 3 times is not more); the
    nearer side's step, 10 times larger here, does not set the scale."""
    assert _jump_edges(_gap_row(3.5, far_step=1.0, near_step=10.0)) == 1
    assert _jump_edges(_gap_row(3.0, far_step=1.0, near_step=10.0)) == 0
    assert _jump_edges(_gap_row(2.5, far_step=1.0, near_step=10.0)) == 0
    assert _jump_edges(_gap_row(7.0, far_step=1.0, near_step=0.1), gap_ratio=6.0) == 1
    assert _jump_edges(_gap_row(5.5, far_step=1.0, near_step=0.1), gap_ratio=6.0) == 0


def test_where_the_farther_pixel_has_nothing_beyond_it_the_nearer_side_sets_the_scale():
    """Where the pixel beyond the farther one is background or another model (or off the
    image), the step from the nearer pixel to the one beyond it sets the scale instead."""
    for model, far_id in ((1, 0), (1, 2), (2, 1)):
        options = dict(beyond_far=False, far_id=far_id, model=model)
        assert _jump_edges(_gap_row(3.5, far_step=100.0, near_step=1.0, **options)) == 1
        assert _jump_edges(_gap_row(2.5, far_step=0.01, near_step=1.0, **options)) == 0
    off_image = _gap_row(3.5, far_step=1.0, near_step=1.0)
    off_image = {k: x[:, :4] for k, x in off_image.items()}
    assert _jump_edges(off_image) == 1
    off_image = _gap_row(2.5, far_step=1.0, near_step=1.0)
    off_image = {k: x[:, :4] for k, x in off_image.items()}
    assert _jump_edges(off_image) == 0
    # with nothing beyond either side there is no scale: the jump counts as a seam
    assert _jump_edges(_gap_row(50.0, far_step=1.0, near_step=1.0, beyond_far=False, beyond_near=False)) == 0


def test_models_of_different_ids_are_parted_whatever_their_colours():
    """Step 4: a different id is a different colour, even where u and v agree and the two
    surface points touch in 3-D; the background parts from a model in either order."""
    image = _image([[1, 1, 2, 2, 0]], Z=[[1.0, 1.0, 2.0, 2.0, 1.0]], P=np.zeros((1, 5, 3)))
    edges = classify(image)
    assert {(p1, p2) for _, _, p1, p2 in _edges(edges)} == {(1, 2), (3, 4)}


def test_the_tolerance_must_be_positive():
    """A tolerance of 0 would part every two pixels whose colours differ at all, a negative
    one every two pixels: both are refused."""
    ids = np.zeros((3, 3))
    ids[1, 1] = 1
    for tolerance in (0.0, -0.5, -2.0):
        with pytest.raises(ValueError, match="tolerance must be positive"):
            classify(_image(ids), tolerance=tolerance)
    assert len(classify(_image(ids), tolerance=1e-6)["tail"]) == 4


def test_a_covered_pixel_without_a_finite_u_v_z_or_p_is_refused():
    """Every pass must be finite where the model covers a pixel (background pixels may hold
    anything, Z there is +inf): one NaN or infinite value in any of u, v, Z or P is refused."""
    ids = np.zeros((3, 3))
    ids[1, 1] = 1
    u = np.full((3, 3), np.nan)
    u[1, 1] = 0.5
    assert len(classify(_image(ids, u=u))["tail"]) == 4  # NaN on the background only: four edges
    for name, bad in (("u", np.nan), ("v", np.inf), ("Z", np.inf), ("Z", np.nan), ("P", np.nan), ("P", -np.inf)):
        image = _image(ids)
        image[name] = image[name].copy()
        if name == "P":
            image[name][1, 1, 2] = bad
        else:
            image[name][1, 1] = bad
        with pytest.raises(UvImageError, match="finite"):
            classify(image)


# --- the types (steps 6–9): border confidences in closed form ---------------------------------

GRADIENT = 0.02  # parameter units per pixel, below the tolerance 0.05: neighbours are one surface


def _block(u0=0.025, v1=0.99):
    """An 8 x 10 image with a 4 x 6 block of one model at rows 2..5, cols 2..7: u grows by
    GRADIENT per column from ``u0``, v by GRADIENT per row up to ``v1`` at the bottom row."""
    rows, cols = np.mgrid[0:8, 0:10]
    ids = ((rows >= 2) & (rows <= 5) & (cols >= 2) & (cols <= 7)).astype(float)
    u = u0 + GRADIENT * (cols - 2)
    v = v1 - GRADIENT * (5 - rows)
    return _image(ids, u=u, v=v)


def _expected_confidence(image, edges, borders=BORDERS, periodic=(False, False)) -> np.ndarray:
    """§4.1's confidences for a block of linear u (along x) and v (along y) over background:
    near = clip(2 - |x1 - extremum| / GRADIENT, 0, 1), times 0.6 + 0.4 |n · ∇x| / |∇x| with
    n the step from p1 to p2; the silhouette 1 - the largest."""
    W = image["u"].shape[1]
    r1, c1 = np.divmod(edges["p1"], W)
    r2, c2 = np.divmod(edges["p2"], W)
    crossing = {0: np.abs(c2 - c1), 1: np.abs(r2 - r1)}  # |n . grad| / |grad| for grad along x (u), y (v)
    x1 = {0: image["u"].ravel()[edges["p1"]], 1: image["v"].ravel()[edges["p1"]]}
    conf = np.zeros((len(r1), 5))
    for k, label in enumerate(BORDERS):
        axis, extremum = divmod(k, 2)
        if label in borders and not periodic[axis]:
            near = np.clip(2.0 - np.abs(x1[axis] - extremum) / GRADIENT, 0.0, 1.0)
            conf[:, 1 + k] = near * (0.6 + 0.4 * crossing[axis])
    conf[:, 0] = 1.0 - conf[:, 1:].max(axis=1)
    return conf


def test_border_confidences_follow_the_distance_to_the_extremum_and_the_crossing():
    """§4.1: "if u at p1 was found to be very near 0 ... a border at u = 0": the left column
    lies 1.25 gradient steps from u = 0 (near 0.75), the bottom row half a step from v = 1
    (near 1), each weighted by how squarely the parameter's gradient crosses the edge (1
    across, 0.6 along); the highest wins, the silhouette's being 1 - the largest border's."""
    image = _block()
    edges = classify(image, tolerance=0.05)
    assert len(edges["tail"]) == 2 * (4 + 6)
    expected = _expected_confidence(image, edges)
    np.testing.assert_allclose(edges["confidence"], expected, atol=1e-9)
    np.testing.assert_array_equal(edges["type"], np.argmax(expected, axis=1))
    # what the cases hold: the left side u0 (0.75), the bottom v1 (1.0), the top and the
    # right side's upper three silhouette (nothing near an extremum)
    left = edges["p2"] % 10 == 1
    assert np.allclose(edges["confidence"][left, 1], 0.75) and np.all(edges["type"][left] == 1)
    bottom = edges["p2"] // 10 == 6
    assert np.allclose(edges["confidence"][bottom, 4], 1.0) and np.all(edges["type"][bottom] == 4)
    assert np.all(edges["type"][(edges["p2"] // 10 == 1) | ((edges["p2"] % 10 == 8) & (edges["p1"] // 10 < 5))] == 0)


def test_border_confidences_near_u1_and_v0_mirror_those_near_u0_and_v1():
    """The block mirrored: u from 0.875 to 0.975 and v from 0.01 at the top: the right side
    lies 1.25 steps from u = 1 (0.75), the top half a step from v = 0 (1.0)."""
    rows, cols = np.mgrid[0:8, 0:10]
    image = _block()
    image = dict(image, u=0.875 + GRADIENT * (cols - 2), v=0.01 + GRADIENT * (rows - 2))
    edges = classify(image, tolerance=0.05)
    expected = _expected_confidence(image, edges)
    np.testing.assert_allclose(edges["confidence"], expected, atol=1e-9)
    right, top = edges["p2"] % 10 == 8, edges["p2"] // 10 == 1
    assert np.allclose(edges["confidence"][right, 2], 0.75) and np.allclose(edges["confidence"][top, 3], 1.0)


def test_only_the_border_kinds_the_model_has_and_no_periodic_ones_get_a_confidence():
    """``borders`` names the kinds the model has (a sphere's poles are none); a periodic
    direction has no borders whatever it says: their confidences are 0, and the silhouette
    takes what they would have had."""
    image = _block()
    for borders, periodic in ((("border:u0",), (False, False)), (("border:v1",), (False, False)),
                              (BORDERS, (True, False)), (BORDERS, (False, True)), ((), (False, False))):
        edges = classify(image, tolerance=0.05, borders=borders, periodic=periodic)
        np.testing.assert_allclose(edges["confidence"], _expected_confidence(image, edges, borders, periodic), atol=1e-9)
    assert np.all(classify(image, tolerance=0.05, borders=())["type"] == 0)


def test_a_pixel_without_neighbours_on_its_surface_takes_the_tolerance_as_its_gradient():
    """A model one pixel in size has no gradient: |∇u| is taken as the tolerance per pixel,
    crossing every edge squarely; u = 0.06 with tolerance 0.05 is 1.2 steps from u = 0
    (near 0.8) on all four edges, 18.8 from u = 1, and v = 0.5 is far from both."""
    ids = np.zeros((3, 3))
    ids[1, 1] = 1
    edges = classify(_image(ids, u=np.full((3, 3), 0.06)), tolerance=0.05)
    np.testing.assert_allclose(edges["confidence"], np.tile([0.2, 0.8, 0, 0, 0], (4, 1)), atol=1e-12)
    assert np.all(edges["type"] == 1)


def _fold(u_far, v_far=0.8, far_id=1):
    """Three rows of four pixels: two columns of the nearer surface (u 0.01 and 0.03 towards
    the boundary, v 0.2) and two of a farther one (``u_far``, ``v_far``, model ``far_id``), 10
    away in 3-D. The middle row's pixel 5 is the closer pixel of the edge looked at."""
    rows, cols = np.mgrid[0:3, 0:4]
    P = np.stack([cols / 100.0, rows / 100.0, np.where(cols >= 2, 10.0, 0.0)], axis=-1)
    far = cols >= 2
    return _image(np.where(far, far_id, 1), u=np.where(far, u_far, [0.01, 0.03, 0, 0]), v=np.where(far, v_far, 0.2),
                  Z=np.where(far, 2.0, 1.0), P=P)


def test_a_border_needs_the_farther_pixel_farther_from_the_extremum_on_the_same_model():
    """The other half of "u at p1 very near 0 and u at p2 large": where p2 is the same model
    (seen past a fold), its confidence is scaled by how much farther from the extremum p2
    lies than p1, in tolerances, clipped to [0, 1]; another model or the background passes.
    p1's gradient is taken on its own surface only: from its left neighbour (0.02, near
    u = 0 clip(2 - 0.03 / 0.02) = 0.5, crossed squarely), not from the far pixel across the
    jump (u 0.5 would make it 0.245 and the confidence 1)."""
    for u_far, far in ((0.5, 1.0), (0.06, 0.6), (0.045, 0.3), (0.01, 0.0)):
        edges = classify(_fold(u_far), tolerance=0.05)
        (k,) = np.flatnonzero(edges["p1"] == 5)
        assert edges["confidence"][k, 1] == pytest.approx(0.5 * far, abs=1e-12), u_far
        assert edges["confidence"][k, 0] == pytest.approx(1.0 - 0.5 * far, abs=1e-12), u_far
    edges = classify(_fold(0.01, far_id=2), tolerance=0.05)
    (k,) = np.flatnonzero(edges["p1"] == 5)
    assert edges["confidence"][k, 1] == pytest.approx(0.5, abs=1e-12)
    # mirrored, u -> 1 - u: the same near u = 1 (column 2 of the confidences)
    for u_far, far in ((0.5, 1.0), (0.06, 0.6), (0.045, 0.3), (0.01, 0.0)):
        image = _fold(u_far)
        edges = classify(dict(image, u=1.0 - image["u"]), tolerance=0.05)
        (k,) = np.flatnonzero(edges["p1"] == 5)
        assert edges["confidence"][k, 2] == pytest.approx(0.5 * far, abs=1e-12), u_far


# --- _smoothed_types ------------------------------------------------------------------------

def test_types_are_chosen_from_confidences_summed_over_two_edges_either_side_along_the_contour():
    """Along a closed contour of 8 edges (listed out of order), edge 3 alone prefers u0 and
    edges 5, 6 prefer v1 by a little; summed over a window of 2 edges either way the run of
    u1 around them wins at 3, the v1 pair does not; an open contour sums only what it has."""
    contour_order = np.array([4, 0, 6, 2, 7, 1, 3, 5])  # the walk: edge 4, then 0, then 6, ...
    contour = np.full(8, -1)
    contour[contour_order] = np.roll(contour_order, -1)
    conf = np.zeros((8, 5))
    conf[:, 2] = 0.6                      # u1 everywhere
    conf[3] = [0.1, 0.9, 0.2, 0.0, 0.0]   # edge 3: u0 on its own
    conf[[5, 6], 4] = 0.7                 # edges 5 and 6: v1 on their own, a little above u1
    own = np.argmax(conf, axis=1)
    assert own[3] == 1 and own[5] == own[6] == 4
    totals = np.zeros_like(conf)
    for position, edge in enumerate(contour_order):
        window = [contour_order[(position + k) % 8] for k in range(-2, 3)]
        totals[edge] = conf[window].sum(axis=0)
    expected = np.argmax(totals, axis=1)
    np.testing.assert_array_equal(_smoothed_types(conf, contour), expected)
    assert expected[3] == 2  # joined the u1 run
    # an open contour: 0 -> 1 -> 2 -> 3 -> 4; edge 0 sums edges 0..2, edge 2 sums 0..4
    contour = np.array([1, 2, 3, 4, -1])
    conf = np.array([[0.0, 1.0, 0, 0, 0], [0.0, 0, 0.6, 0, 0], [0.0, 0, 0.6, 0, 0],
                     [0.0, 0, 0, 0.9, 0], [0.0, 0, 0, 0.9, 0]])
    # edge 0: u0 1.0 against u1 1.2 -> u1; edge 4 (2..4): v0 1.8 -> v0; edge 1 (0..3): u1 1.2 vs u0 1, v0 0.9 -> u1
    np.testing.assert_array_equal(_smoothed_types(conf, contour), [2, 2, 3, 3, 3])


def test_types_are_chosen_from_windows_of_both_sides_on_closed_and_open_contours():
    """The window against its definition on random confidences: contours of 3 to 14 edges
    in a random order, closed (the window wraps round) or open (it stops at the ends), and
    several contours at once; each edge's type is the argmax of its confidences summed
    over the edges up to two before and two after it along its own contour."""
    rng = np.random.default_rng(11)
    for _ in range(20):
        lengths, closed = rng.integers(3, 15, size=3), rng.random(3) < 0.5
        n = int(lengths.sum())
        walk = rng.permutation(n)  # edge ids along the contours, one after another
        contour, windows = np.full(n, -1), {}
        for start, length, is_closed in zip(np.cumsum(lengths) - lengths, lengths, closed):
            path = walk[start:start + length]
            contour[path[:-1]] = path[1:]
            if is_closed:
                contour[path[-1]] = path[0]
            for i, edge in enumerate(path):
                near = [i + k for k in range(-2, 3)]
                windows[edge] = [path[j % length] for j in near] if is_closed else [path[j] for j in near
                                                                                     if 0 <= j < length]
        conf = rng.random((n, 5))
        expected = [np.argmax(conf[windows[e]].sum(axis=0)) for e in range(n)]
        np.testing.assert_array_equal(_smoothed_types(conf, contour), expected)


# --- the whole of CLASSIFY against a pixel-by-pixel reference -------------------------------

def _reference_classify(image, *, tolerance, periodic, gap_ratio, borders):
    """CLASSIFY written out one boundary and one pixel at a time from the module's rules
    (its docstrings and §4.1), for :func:`classify` to be compared with: the edges as
    (tail, head, p1, p2) and each one's five confidences."""
    u, v, ids, Z, P = (image[k] for k in ("u", "v", "id", "Z", "P"))
    H, W = ids.shape

    def apart(a, b, wrap):  # parameter distance, the short way round where periodic
        d = abs(a - b)
        return min(d % 1.0, 1.0 - d % 1.0) if wrap else d

    def covered(r, c):
        return 0 <= r < H and 0 <= c < W and ids[r, c] > 0

    def same_surface(p, q):  # same model, colours within the tolerance
        return (covered(*q) and ids[p] == ids[q] and apart(u[p], u[q], periodic[0]) <= tolerance
                and apart(v[p], v[q], periodic[1]) <= tolerance)

    def step_beyond(p, other):  # 3-D step from p to the pixel beyond it (away from other), on p's model
        q = (2 * p[0] - other[0], 2 * p[1] - other[1])
        return float(np.linalg.norm(P[p] - P[q])) if covered(*q) and ids[q] == ids[p] else np.inf

    def gradient(x, p):  # (d/dcol, d/drow) at p from its neighbours on its surface
        g = []
        for lo, hi in (((p[0], p[1] - 1), (p[0], p[1] + 1)), ((p[0] - 1, p[1]), (p[0] + 1, p[1]))):
            has_lo, has_hi = covered(*lo) and same_surface(p, lo), covered(*hi) and same_surface(p, hi)
            if has_lo and has_hi:
                g.append((x[hi] - x[lo]) / 2)
            elif has_lo or has_hi:
                g.append(x[hi] - x[p] if has_hi else x[p] - x[lo])
            else:
                g.append(np.nan)
        return np.array(g)

    edges, confidences = [], []
    for a in np.ndindex(H, W):
        for b, vertical in (((a[0], a[1] + 1), True), ((a[0] + 1, a[1]), False)):
            if b[0] >= H or b[1] >= W or (ids[a] == 0 and ids[b] == 0):
                continue
            if ids[a] > 0 and ids[b] > 0 and ids[a] == ids[b]:
                if apart(u[a], u[b], periodic[0]) <= tolerance and apart(v[a], v[b], periodic[1]) <= tolerance:
                    continue  # one colour
                near, far = (a, b) if Z[a] <= Z[b] else (b, a)
                step = step_beyond(far, near)
                if not np.isfinite(step):
                    step = step_beyond(near, far)
                if np.linalg.norm(P[a] - P[b]) <= gap_ratio * step:
                    continue  # neighbours on the surface: a seam or a pole
            a_closer = ids[a] > 0 and (ids[b] == 0 or Z[a] <= Z[b])
            p1, p2 = (a, b) if a_closer else (b, a)
            # corners (x, y) = (col, row) shared by a and b; walked with p1 on the left (y down)
            start, end = ((a[1] + 1, a[0]), (a[1] + 1, a[0] + 1)) if vertical else ((a[1], a[0] + 1), (a[1] + 1, a[0] + 1))
            if (p1[1] - p2[1], p1[0] - p2[0]) == (0, 1) or (p1[1] - p2[1], p1[0] - p2[0]) == (-1, 0):
                start, end = end, start
            n = np.array([p2[1] - p1[1], p2[0] - p1[0]], float)
            conf = np.zeros(5)
            for k, label in enumerate(BORDERS):
                axis, extremum = divmod(k, 2)
                if periodic[axis] or label not in borders:
                    continue
                x = (u, v)[axis]
                g = gradient(x, p1)
                magnitude = float(np.hypot(*g))
                if np.isfinite(magnitude) and magnitude > 0:
                    crossing = abs(g @ n) / magnitude
                else:
                    magnitude, crossing = tolerance, 1.0
                d1 = abs(x[p1] - extremum)
                near_border = np.clip(2.0 - d1 / magnitude, 0.0, 1.0)
                far_side = 1.0
                if ids[p2] > 0 and ids[p2] == ids[p1]:
                    far_side = np.clip((abs(x[p2] - extremum) - d1) / tolerance, 0.0, 1.0)
                conf[1 + k] = near_border * far_side * (0.6 + 0.4 * crossing)
            conf[0] = 1.0 - conf[1:].max()
            edges.append((start[1] * (W + 1) + start[0], end[1] * (W + 1) + end[0], p1[0] * W + p1[1], p2[0] * W + p2[1]))
            confidences.append(conf)
    return edges, np.array(confidences)


def _scene() -> dict:
    """A 9 x 11 uv-image of everything CLASSIFY tells apart: model 1 over columns 1..7, down
    to the image's top edge, u and v curved (quadratic) so that central and one-sided
    differences differ (each along both axes, so that its gradient crosses the edges at an
    angle), u near 0 at its left side and v near 1 at its bottom (rows 0..7; row 8 is
    background); a fold (a patch of far-off surface seen through it, its middle row
    farther and the others nearer than what is around it); a texture seam where u jumps by
    0.5 and the surface goes on in 3-D; model 2 on its right, nearer, its u across 0 ≡ 1
    from column 8 to 9 and v from row 2 to 3 (seams too where they are not periodic); and
    background."""
    rows, cols = np.mgrid[0:9, 0:11].astype(float)
    ids = np.where((cols >= 1) & (cols <= 7) & (rows <= 7), 1.0, 0.0)
    ids[2:7, 8:11] = 2.0
    u = 0.004 + 0.012 * cols + 0.002 * cols ** 2 + 0.001 * rows ** 2
    v = 0.98 - 0.004 * (7 - rows) - 0.0015 * (7 - rows) ** 2 + 0.0004 * cols ** 2
    Z = 5.0 + 0.01 * rows + 0.013 * cols
    P = np.stack([cols, rows, np.zeros_like(cols)], axis=-1) / 100.0
    fold = (rows >= 3) & (rows <= 5) & (cols >= 2) & (cols <= 4)
    u[fold], v[fold] = 0.6 + 0.01 * cols[fold], 0.3 + 0.01 * rows[fold]
    Z[fold] += np.where(rows[fold] == 4, 2.0, -1.0)
    P[fold, 2] = 0.5
    seam = (cols == 6) | (cols == 7)
    u[seam] += 0.5
    two = ids == 2
    u[two] = (0.99 + 0.02 * (cols[two] - 8)) % 1.0  # 0.99, 0.01, 0.03: across u = 0 ≡ 1 when u is periodic
    v[two] = (0.99 + 0.012 * (rows[two] - 2) + 0.003 * (cols[two] - 8) ** 2) % 1.0  # across v = 0 ≡ 1 too
    Z[two] = 4.0 + 0.01 * rows[two]
    P[two, 2] = -1.0
    return _image(ids, u=u, v=v, Z=Z, P=P)


def _edge_scene() -> dict:
    """A 4 x 5 ring of one surface round the image's edges, background inside: every pixel
    beside the background has neighbours across the image's edge whose flat index would wrap
    to the far side of the image, on the same surface (colours within the tolerance 0.2 of
    the test), so a neighbour taken across the edge would change a gradient."""
    rows, cols = np.mgrid[0:4, 0:5].astype(float)
    ids = np.ones((4, 5))
    ids[1:3, 1:4] = 0.0
    ids[[0, 3], 2] = 0.0
    u = 0.05 + 0.03 * cols + 0.01 * rows ** 2
    v = 0.97 - 0.02 * rows - 0.01 * cols ** 2
    return _image(ids, u=u, v=v, Z=5.0 + 0.01 * rows + 0.02 * cols)


def _tie_scene(left: float = 2.0, right: float = 1.0) -> dict:
    """A 4 x 8 uv-image at one depth throughout, in sixteenths (exact in binary): model
    ``left`` over columns 1..3, u stepping by exactly the tolerance 0.25 from column to
    column and v by exactly 0.25 between rows 0 and 1 (neighbours on one surface still: a
    jump is "more than the tolerance"); model ``right`` over columns 4..7, its colours
    within the tolerance of the other's where they meet (another surface all the same:
    another id, of either order), with a jump in u between columns 5 and 6 across a 3-D gap
    of 0.1, 0.01 beyond column 6 but 1.0 beyond column 5 (so which of the two is taken as
    the farther decides it)."""
    rows, cols = np.mgrid[0:4, 0:8].astype(float)
    ids = np.where(cols >= 4, right, np.where(cols >= 1, left, 0.0))
    u = np.select([cols >= 6, cols >= 4], [0.25 + (cols - 6) / 16, 0.625 + (cols - 4) / 16],
                  0.0625 + 0.25 * (cols - 1)) + rows / 64
    v = np.array([0.5, 0.75, 0.8125, 0.875])[rows.astype(int)] + cols / 128
    x = np.array([0.0, 0.01, 0.02, 0.03, 0.04, 1.04, 1.14, 1.15])[cols.astype(int)]
    P = np.stack([x, rows / 100, np.zeros_like(x)], axis=-1)
    return _image(ids, u=u, v=v, Z=np.full((4, 8), 5.0), P=P)


@pytest.mark.parametrize("periodic", [(False, False), (True, False), (False, True)])
def test_classify_matches_a_pixel_by_pixel_reference(periodic):
    """Every edge of a small scene of folds, a seam, two models and the image's edges, its
    closer and farther pixel, its direction and its five confidences, as a pixel-by-pixel
    reading of the rules gives them; with u or v periodic (no borders of that parameter,
    colours compared modulo 1) and with only some border kinds; on a ring of one surface
    round the image's edges, whose neighbours are never taken across them; and where
    colours differ by exactly the tolerance and two models meet at one depth (the first
    pixel, left or above, is then the closer, as the 3-D gap test takes the other as the
    farther)."""
    for image, tolerance, count in ((_scene(), 0.05, 41), (_edge_scene(), 0.2, 12), (_tie_scene(), 0.25, 12),
                                     (_tie_scene(1.0, 2.0), 0.25, 12)):
        for borders in (BORDERS, ("border:u0", "border:v1")):
            options = dict(tolerance=tolerance, periodic=periodic, gap_ratio=3.0, borders=borders)
            edges = classify(image, **options)
            expected, confidence = _reference_classify(image, **options)
            got = list(zip(*(edges[k].tolist() for k in ("tail", "head", "p1", "p2"))))
            assert sorted(got) == sorted(expected) and len(got) == len(set(got))
            order = {edge: i for i, edge in enumerate(expected)}
            mine = confidence[[order[edge] for edge in got]]
            np.testing.assert_allclose(edges["confidence"], mine, atol=1e-12)
            np.testing.assert_array_equal(edges["type"], np.argmax(mine, axis=1))
            assert len(got) == count  # the outlines of the fold, of model 2 and model 1's left side; the ring's inside; three sides
