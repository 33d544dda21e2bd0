"""Composite: Porter-Duff over, depth order of layers, ink on top, colours kept end to end."""

import numpy as np
import pytest

from celtex.nodes.colour import to_scene_linear
from celtex.nodes.composite import composite_frame, over, preview, shade_layer
from celtex.nodes.scan import ink_matte

SRGB = "sRGB Encoded Rec.709 (sRGB)"
SHAPE = (6, 8)


def _flat(rgb, alpha) -> np.ndarray:
    """A premultiplied RGBA image of one straight colour and one alpha."""
    out = np.empty(SHAPE + (4,), np.float32)
    out[..., :3] = np.asarray(rgb) * alpha
    out[..., 3] = alpha
    return out


def test_over_is_the_porter_duff_formula() -> None:
    rng = np.random.default_rng(7)
    alpha_a, alpha_b = rng.random((2, 50, 1))
    a = np.concatenate([rng.random((50, 3)) * alpha_a, alpha_a], 1)
    b = np.concatenate([rng.random((50, 3)) * alpha_b, alpha_b], 1)
    got = over(a, b)
    np.testing.assert_allclose(got[:, :3], a[:, :3] + (1 - alpha_a) * b[:, :3], rtol=1e-6)
    np.testing.assert_allclose(got[:, 3:], alpha_a + alpha_b - alpha_a * alpha_b, rtol=1e-6)
    np.testing.assert_allclose(over(a[:1] * 0, b[:1]), b[:1].astype(np.float32))  # clear over b is b
    opaque = a.copy()
    opaque[:, 3] = 1
    np.testing.assert_allclose(over(opaque, b), opaque.astype(np.float32))  # opaque hides b


def test_nearer_layer_wins_regardless_of_list_order() -> None:
    red, blue = _flat((1, 0, 0), 1.0), _flat((0, 0, 1), 1.0)
    near, far = np.full(SHAPE, 2.0), np.full(SHAPE, 5.0)
    # Red is nearer on the left half, blue on the right half.
    red_depth = np.where(np.arange(SHAPE[1]) < 4, near, far + 1)
    ink = np.zeros(SHAPE + (4,))
    for layers in ([(red, red_depth), (blue, far)], [(blue, far), (red, red_depth)]):
        frame = composite_frame(None, layers, ink)
        np.testing.assert_array_equal(frame[:, :4], np.broadcast_to([1, 0, 0, 1], (6, 4, 4)))
        np.testing.assert_array_equal(frame[:, 4:], np.broadcast_to([0, 0, 1, 1], (6, 4, 4)))


def test_partly_transparent_nearer_layer_goes_over_the_farther() -> None:
    glass, wall = _flat((0, 1, 0), 0.25), _flat((1, 0, 0), 1.0)
    for layers in ([(glass, np.ones(SHAPE)), (wall, np.full(SHAPE, 3.0))],
                   [(wall, np.full(SHAPE, 3.0)), (glass, np.ones(SHAPE))]):
        frame = composite_frame(None, layers, np.zeros(SHAPE + (4,)))
        np.testing.assert_allclose(frame[0, 0], [0.75, 0.25, 0, 1], atol=1e-6)


def test_without_depth_later_layers_go_over_earlier_ones() -> None:
    red, blue = _flat((1, 0, 0), 1.0), _flat((0, 0, 1), 0.5)
    frame = composite_frame(None, [(red, None), (blue, None)], np.zeros(SHAPE + (4,)))
    np.testing.assert_allclose(frame[0, 0], [0.5, 0, 0.5, 1], atol=1e-6)


def test_ink_stays_on_top_of_plate_and_layers() -> None:
    plate = np.full(SHAPE + (3,), 0.2, np.float32)
    layer = _flat((0.9, 0.5, 0.1), 1.0)
    ink = np.zeros(SHAPE + (4,), np.float32)
    ink[2, :, 3] = 1.0  # a black line across row 2
    ink[3, :, 3] = 0.5  # and its soft edge
    frame = composite_frame(plate, [(layer, np.full(SHAPE, 0.1))], ink)  # layer very near the camera
    np.testing.assert_array_equal(frame[2], np.broadcast_to([0, 0, 0, 1], (8, 4)))
    np.testing.assert_allclose(frame[3], np.broadcast_to([0.45, 0.25, 0.05, 1], (8, 4)), atol=1e-6)
    np.testing.assert_allclose(frame[0], np.broadcast_to([0.9, 0.5, 0.1, 1], (8, 4)), atol=1e-6)


def test_flat_colour_paints_each_layer_by_its_alpha() -> None:
    textured = np.random.default_rng(8).random(SHAPE + (4,)).astype(np.float32)
    textured[..., :3] *= textured[..., 3:]
    frame = composite_frame(None, [(textured, None)], np.zeros(SHAPE + (4,)), flat_colour=(0.8, 0.3, 0.1))
    np.testing.assert_allclose(frame[..., :3], np.array([0.8, 0.3, 0.1]) * textured[..., 3:], rtol=1e-6)
    np.testing.assert_allclose(frame[..., 3], textured[..., 3])
    two = composite_frame(None, [(_flat((1, 1, 1), 1.0), None), (_flat((1, 1, 1), 0.5), None)],
                          np.zeros(SHAPE + (4,)), flat_colour=[(1, 0, 0), (0, 0, 1)])
    np.testing.assert_allclose(two[0, 0], [0.5, 0, 0.5, 1], atol=1e-6)


def test_painted_colours_survive_scan_composite_and_preview() -> None:
    """An sRGB plate, a flat-painted layer and red ink come back as painted through the preview."""
    plate_srgb, paint_srgb, ink_srgb = (0.35, 0.6, 0.85), (0.95, 0.55, 0.1), (0.8, 0.1, 0.15)
    plate = np.broadcast_to(to_scene_linear(np.array(plate_srgb, np.float32), SRGB), SHAPE + (3,))
    paint = to_scene_linear(np.array(paint_srgb, np.float32), SRGB)
    layer = np.zeros(SHAPE + (4,), np.float32)
    layer[:, 4:, 3] = 1.0  # the character covers the right half
    scan = np.ones(SHAPE + (3,), np.float32)
    scan[:, 6] = ink_srgb  # a red line drawn on white paper, scanned
    # Red ink is about 0.2 "paper-like" (lightness); a black point above it makes it full strength.
    ink = ink_matte(scan, colourspace=SRGB, black_point=0.3, white_point=0.99, paper_colour=(1, 1, 1),
                    min_speck_area=0)
    assert np.all(ink[:, 6, 3] == 1.0) and np.all(ink[:, :6, 3] == 0)
    shown = preview(composite_frame(plate, [(layer, None)], ink, flat_colour=paint))
    tolerance = 0.02 / 255.0  # measured at most 0.0027 / 255 (the plate), 0.0009 / 255 (the ink)
    assert np.abs(shown[:, :4, :3] - plate_srgb).max() < tolerance
    assert np.abs(shown[:, [4, 5, 7], :3] - paint_srgb).max() < tolerance
    assert np.abs(shown[:, 6, :3] - ink_srgb).max() < tolerance
    assert np.all(shown[..., 3] == 1.0)


def test_preview_unpremultiplies_soft_edges() -> None:
    half_grey = _flat((0.2140411, 0.2140411, 0.2140411), 0.5)  # sRGB 0.5 at half alpha
    shown = preview(half_grey)
    np.testing.assert_allclose(shown[..., :3], 0.5, rtol=0, atol=1e-5)  # measured 4.8e-7
    np.testing.assert_allclose(shown[..., 3], 0.5)


def test_bad_layers_are_refused() -> None:
    ink = np.zeros(SHAPE + (4,))
    layer = _flat((1, 1, 1), 1.0)
    with pytest.raises(ValueError, match="either every layer has a depth or none has"):
        composite_frame(None, [(layer, np.ones(SHAPE)), (layer, None)], ink)
    with pytest.raises(ValueError, match=r"layer 0 must be premultiplied RGBA of shape \(6, 8, 4\)"):
        composite_frame(None, [(layer[..., :3], None)], ink)
    with pytest.raises(ValueError, match="depth must be"):
        composite_frame(None, [(layer, np.ones((2, 2)))], ink)
    with pytest.raises(ValueError, match="NaN"):
        composite_frame(None, [(layer, np.full(SHAPE, np.nan))], ink)
    with pytest.raises(ValueError, match="the plate"):
        composite_frame(np.zeros((2, 2, 3)), [], ink)
    with pytest.raises(ValueError, match="flat_colour"):
        composite_frame(None, [(layer, None)], ink, flat_colour=[(1, 0, 0), (0, 1, 0)])


def test_a_lit_layer_is_its_colour_times_ambient_plus_diffuse_plus_its_highlight() -> None:
    rng = np.random.default_rng(9)
    layer = _flat((0.5, 0.25, 1.0), 0.5)
    diffuse, specular = rng.random(SHAPE + (3,)), rng.random(SHAPE + (3,))
    lit = shade_layer(layer, diffuse, specular, ambient=0.1)
    np.testing.assert_allclose(lit[..., :3], layer[..., :3] * (0.1 + diffuse) + specular * 0.5, rtol=1e-6)
    np.testing.assert_array_equal(lit[..., 3], layer[..., 3])
    np.testing.assert_allclose(shade_layer(layer, diffuse, ambient=0.0)[..., :3], layer[..., :3] * diffuse, rtol=1e-6)
    # in the composite: lit before the depth order and the ink, after flat paint
    ink = np.zeros(SHAPE + (4,))
    ink[0, 0, 3] = 1.0
    frame = composite_frame(None, [(layer, None)], ink, flat_colour=(1, 1, 1), shading=[(diffuse, None)], ambient=0.1)
    np.testing.assert_allclose(frame[1:, :, :3], (0.5 * (0.1 + diffuse))[1:], rtol=1e-6)
    np.testing.assert_array_equal(frame[0, 0], [0, 0, 0, 1])
    with pytest.raises(ValueError, match="2 shading passes for 1 layers"):
        composite_frame(None, [(layer, None)], ink, shading=[(diffuse, None)] * 2)
    with pytest.raises(ValueError, match="the diffuse pass must be"):
        shade_layer(layer, diffuse[:2])
