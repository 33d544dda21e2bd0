"""Scan: ink coverage from synthetic scans with known strokes, and from real line art."""

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from celtex.nodes.imageio import read_image, write_png8
from celtex.nodes.scan import ink_matte

SRGB = "sRGB Encoded Rec.709 (sRGB)"


def _srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding, written out independently of OCIO."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, linear * 12.92, 1.055 * linear ** (1 / 2.4) - 0.055)


def _segment_distance(shape: tuple[int, int], p0, p1) -> np.ndarray:
    """Distance from every pixel centre to the segment p0-p1 (image space, px)."""
    y, x = np.mgrid[0:shape[0], 0:shape[1]] + 0.5
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    d = p1 - p0
    t = np.clip(((x - p0[0]) * d[0] + (y - p0[1]) * d[1]) / (d @ d), 0, 1)
    return np.hypot(x - (p0[0] + t * d[0]), y - (p0[1] + t * d[1]))


def _strokes(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Analytic anti-aliased strokes: box-filtered coverage and the true (centre-in) mask."""
    segments = [((20, 30), (230, 60), 5.0), ((40, 200), (200, 120), 3.0), ((128, 20), (140, 230), 4.0)]
    distance_minus_half_width = np.min(
        [_segment_distance(shape, p0, p1) - w / 2 for p0, p1, w in segments], axis=0,
    )
    coverage = np.clip(0.5 - distance_minus_half_width, 0.0, 1.0)
    return coverage, distance_minus_half_width < 0


def _synthetic_scan(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    shape = (256, 256)
    coverage, truth = _strokes(shape)
    grain = ndimage.gaussian_filter(rng.normal(size=shape), 2.0)
    paper = 0.85 + 0.06 * grain / grain.std()  # linear reflectance of textured paper
    reflectance = paper * (1 - coverage) + 0.02 * coverage + rng.normal(0, 0.01, shape)
    specks = np.zeros(shape, bool)
    for cx, cy in rng.uniform(10, 246, (12, 2)):
        specks |= np.hypot(*(np.mgrid[0:256, 0:256][::-1] + 0.5 - np.array([cx, cy])[:, None, None])) < 1.2
    specks &= ndimage.distance_transform_edt(~truth) > 6  # dust, not touching the strokes
    reflectance[specks] = 0.03
    encoded = np.round(_srgb_encode(reflectance) * 255) / 255  # an 8-bit sRGB scan
    return np.repeat(encoded[..., None], 3, axis=2).astype(np.float32), truth, specks


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def test_synthetic_scan_recovers_strokes_and_drops_specks() -> None:
    scan, truth, specks = _synthetic_scan(np.random.default_rng(5))
    assert specks.sum() > 20
    matte = ink_matte(scan, colourspace=SRGB, black_point=0.05, white_point=0.7, min_speck_area=8)
    assert matte.shape == (256, 256, 4) and matte.dtype == np.float32
    assert _iou(matte[..., 3] > 0.5, truth) > 0.97  # measured 0.984
    assert np.all(matte[..., 3][ndimage.binary_dilation(specks, iterations=2)] == 0)
    assert np.all(matte[..., 3][ndimage.distance_transform_edt(~truth) > 4] == 0)  # grain and noise gone
    assert np.all(matte[..., :3] <= matte[..., 3:] + 1e-6)  # premultiplied
    assert np.abs(matte[..., :3][truth]).max() < 0.05  # black ink; measured 0.0497 (ink reflects 0.02)
    # Without speck removal the dust is there: the test above can fail.
    assert (ink_matte(scan, colourspace=SRGB, black_point=0.05, white_point=0.7, min_speck_area=0)[..., 3][specks] > 0.5).any()


def test_coverage_is_linear_in_linear_light() -> None:
    # A pixel a quarter covered by black ink on white paper reflects 3/4 of the light.
    coverage = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    encoded = _srgb_encode(1.0 - coverage)
    scan = np.repeat(encoded[None, :, None], 3, axis=2).astype(np.float32)
    matte = ink_matte(scan, colourspace=SRGB, black_point=0.0, white_point=1.0, min_speck_area=0)
    np.testing.assert_allclose(matte[0, :, 3], coverage, rtol=0, atol=5e-5)  # measured 1.24e-5


def test_transparent_line_art_is_laid_on_white() -> None:
    coverage, truth = _strokes((256, 256))
    rgba = np.zeros((256, 256, 4), np.float32)
    rgba[..., 3] = coverage  # black lines, straight alpha, on a transparent background
    matte = ink_matte(rgba, colourspace=SRGB, black_point=0.0, white_point=1.0, min_speck_area=0)
    np.testing.assert_allclose(matte[..., 3], coverage, rtol=0, atol=1e-6)  # measured 9e-8
    assert np.abs(matte[..., :3]).max() < 1e-6  # measured 6e-8


def test_paper_colour_removal_and_coloured_ink() -> None:
    coverage, truth = _strokes((256, 256))
    paper = np.array([0.9, 0.8, 0.4])  # yellow card, linear
    ink = np.array([0.1, 0.1, 0.6])  # blue pencil, linear
    linear = paper * (1 - coverage[..., None]) + ink * coverage[..., None]
    scan = _srgb_encode(linear).astype(np.float32)
    matte = ink_matte(
        scan, colourspace=SRGB, paper_colour=tuple(_srgb_encode(paper)), black_point=0.0,
        white_point=0.95, min_speck_area=0,
    )
    paper_only = ndimage.distance_transform_edt(coverage == 0) > 1
    assert np.all(matte[..., 3][paper_only] == 0)
    assert _iou(matte[..., 3] > 0.5 * matte[..., 3].max(), truth) > 0.98  # measured 0.996
    core = matte[..., 3] > 0.2
    hue = matte[..., :3][core] / matte[..., 3:][core]
    assert np.all(hue[:, 2] > 2 * hue[:, 0])  # the ink stays blue after unmixing the paper


def test_inverted_white_lines_on_black() -> None:
    coverage, truth = _strokes((256, 256))
    scan = np.repeat(_srgb_encode(coverage)[..., None], 3, axis=2).astype(np.float32)
    matte = ink_matte(scan, colourspace=SRGB, invert=True, black_point=0.0, white_point=1.0, min_speck_area=0)
    np.testing.assert_allclose(matte[..., 3], coverage, rtol=0, atol=5e-5)  # measured 1.65e-5
    assert _iou(matte[..., 3] > 0.5, truth) > 0.99  # measured 1.0


def test_bad_options_are_refused() -> None:
    scan = np.ones((4, 4, 3), np.float32)
    with pytest.raises(ValueError, match="black_point < white_point"):
        ink_matte(scan, colourspace=SRGB, black_point=0.8, white_point=0.2)
    with pytest.raises(ValueError, match="shape"):
        ink_matte(np.ones((4, 4)), colourspace=SRGB)
    with pytest.raises(ValueError, match="NaN"):
        ink_matte(np.full((2, 2, 3), np.nan, np.float32), colourspace=SRGB)
    with pytest.raises(ValueError, match="unknown colour space"):
        ink_matte(scan, colourspace="scanner")
    with pytest.raises(ValueError, match="ink's own colour"):
        ink_matte(scan, colourspace=SRGB, paper_colour=(0, 0, 0))


@pytest.mark.parametrize("name", ["2-0.png", "3-1.png"])
def test_real_line_art_gives_a_clean_matte(testdata: Path, name: str) -> None:
    image = read_image(testdata / "lineart/jostc" / name)
    encoded = image.pixels[..., 0]  # grey line art: R = G = B to within the anti-aliasing
    linear = np.where(encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4)
    black_point, white_point = float(linear.min()), 0.9  # the darkest ink; below the paper's haze
    matte = ink_matte(image.pixels, colourspace=image.colourspace or SRGB,
                      black_point=black_point, white_point=white_point, min_speck_area=4)
    # An independent threshold of the file's own 8-bit codes, decoded with the sRGB formula:
    # ink is darker than half-way (in linear light) between the two points; the file's alpha
    # (opaque in these files) must also say ink is there.
    threshold_mask = (linear < 0.5 * (black_point + white_point)) & (image.pixels[..., 3] > 0.5)
    assert threshold_mask.sum() > 3000
    assert _iou(matte[..., 3] > 0.5, threshold_mask) > 0.95
    labels, count = ndimage.label(matte[..., 3] > 0, structure=np.ones((3, 3)))
    sizes = ndimage.sum_labels(matte[..., 3], labels, np.arange(1, count + 1))
    assert sizes.min() >= 4  # no speck left
    # Clean paper: no coverage farther than 4 px from a line (the lines' soft edges reach 3.2).
    far = ndimage.distance_transform_edt(~threshold_mask) > 4
    assert np.all(matte[..., 3][far] == 0)
    write_png8(Path("/tmp") / f"celtex-scan-matte-{name}", np.repeat(1 - matte[..., 3:], 3, axis=2))
