"""Scans of real paper (issue 12 item 10): the paper measured per region (a flat field) and
the levels measured, on synthetic photographs of a known pencil drawing and on real line art.

"Paper read as ink" counts pixels with any coverage (a veil the composite would lay over the
frame) among the paper pixels: those more than 2 px from any of the drawing's strokes.
"Line coverage" is the drawing's ink area, the sum of the coverage, against the same drawing
scanned clean (white paper, even light, no grain) with the same node defaults.
"""

from pathlib import Path

import numpy as np
import pytest
from photographed_scans import clean_scan, drawing, photographed_scan, srgb_encode
from scipy import ndimage

from celtex.nodes.imageio import read_image
from celtex.nodes.scan import BLACK_POINT, WHITE_POINT, ScanNode, ink_matte

SRGB = "sRGB Encoded Rec.709 (sRGB)"
SHAPE = (360, 480)


def _paper_pixels(coverage: np.ndarray) -> np.ndarray:
    return ndimage.distance_transform_edt(coverage == 0) > 2


def _coverage(scan: np.ndarray, **options) -> np.ndarray:
    return ink_matte(scan, colourspace=SRGB, **options)[..., 3]


# (paper grain, sensor noise, light across the sheet, vignetting): the defaults of
# photographed_scan, then dimmer corners, then twice the grain and noise
CONDITIONS = {
    "uneven light": dict(),
    "dark corners": dict(light_range=(0.3, 1.0), vignetting=0.6),
    "coarse grain": dict(grain=0.06, noise=0.015, light_range=(0.3, 1.0), vignetting=0.6),
}


@pytest.mark.parametrize("condition", CONDITIONS)
def test_a_photographed_pencil_drawing_reads_paper_as_paper_and_keeps_its_lines(condition):
    rng = np.random.default_rng(11)
    truth = drawing(SHAPE, rng)
    photo = photographed_scan(truth, rng, **CONDITIONS[condition])
    paper = _paper_pixels(truth)
    coverage = _coverage(photo)
    clean = _coverage(clean_scan(truth))
    veil = np.count_nonzero(coverage[paper] > 0) / paper.sum()
    assert veil <= 0.005  # measured 0.0 in all three
    assert abs(coverage.sum() / clean.sum() - 1) < 0.05  # measured -0.35 %, -0.33 %, -3.0 %
    # the lines are where the drawing's are: at half coverage, as the clean scan's
    line, clean_line = coverage > 0.5, clean > 0.5
    assert (line & clean_line).sum() / (line | clean_line).sum() > 0.95  # measured 0.983, 0.983, 0.968


def test_at_fixed_levels_without_a_flat_field_the_photograph_is_a_grey_veil():
    # what the issue saw (84 % of its frame ink; all of this one): the test above needs the flat field
    rng = np.random.default_rng(11)
    truth = drawing(SHAPE, rng)
    photo = photographed_scan(truth, rng)
    old = _coverage(photo, black_point=BLACK_POINT, white_point=WHITE_POINT, flat_field=False)
    assert np.count_nonzero(old[_paper_pixels(truth)] > 0) / _paper_pixels(truth).sum() > 0.8  # measured 1.0
    # explicit levels are still honoured, on the flat-fielded lightness
    manual = _coverage(photo, black_point=BLACK_POINT, white_point=WHITE_POINT)
    assert np.count_nonzero(manual[_paper_pixels(truth)] > 0) == 0  # measured 0
    with pytest.raises(ValueError, match="both black_point and white_point, or neither"):
        _coverage(photo, black_point=0.1)


def test_the_clean_drawing_keeps_the_default_levels_coverage():
    # clean paper, black-to-grey pencil: the measured levels land where the defaults are
    # relative to the paper and the pencil, so a clean scan's lines keep their coverage
    truth = drawing(SHAPE, np.random.default_rng(11))
    clean = _coverage(clean_scan(truth))
    pencil = 0.3  # photographed_scans.PENCIL: coverage 1 at the pencil's grey, 0 at 70 % of the way to white
    expected = np.clip((pencil + WHITE_POINT * (1 - pencil) - (1 - truth * (1 - pencil)))
                       / ((WHITE_POINT - BLACK_POINT) * (1 - pencil)), 0, 1)
    assert np.abs(clean - expected).max() < 0.02  # measured 0.009 (8-bit rounding)


def test_light_ink_on_dark_card_unevenly_lit_reads_the_card_as_paper():
    rng = np.random.default_rng(4)
    truth = drawing(SHAPE, rng)
    y, x = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    light = 0.5 + 0.5 * x / SHAPE[1]
    card = 0.08 * light * (1 + 0.03 * ndimage.gaussian_filter(rng.normal(size=SHAPE), 1.5) / 0.19)
    chalk = 0.85 * light
    linear = card * (1 - truth) + chalk * truth
    scan = np.repeat(np.round(srgb_encode(linear)[..., None] * 255) / 255, 3, axis=2).astype(np.float32)
    coverage = _coverage(scan, invert=True)
    paper = _paper_pixels(truth)
    assert np.count_nonzero(coverage[paper] > 0) / paper.sum() <= 0.005  # measured 0.0
    assert coverage[truth > 0.99].mean() > 0.9  # measured 0.966: the chalk's cores are ink


def _old_and_new(path: Path) -> tuple[np.ndarray, np.ndarray]:
    image = read_image(path)
    new = ink_matte(image.pixels, colourspace=image.colourspace)[..., 3]
    old = ink_matte(image.pixels, colourspace=image.colourspace, black_point=BLACK_POINT, white_point=WHITE_POINT,
                    flat_field=False)[..., 3]
    return new, old


@pytest.mark.parametrize("name", ["2-0.png", "3-0.png", "rough/21-0.png", "rough/25-0.png"])
def test_clean_real_line_art_scans_as_before(testdata: Path, name: str):
    # the first frame of each of the four drawings; bench/bench_scan.py measures all 14:
    # ink area new/old 0.991-1.000, IoU at half coverage 0.993-1.000, largest change 0.03
    path = testdata / "lineart/jostc" / name
    new, old = _old_and_new(path)
    assert 0.985 < new.sum() / old.sum() < 1.01
    a, b = new > 0.5, old > 0.5
    assert (a & b).sum() / (a | b).sum() > 0.985
    assert np.abs(new - old).max() < 0.05


@pytest.mark.parametrize("shot", ["ball", "carpet", "fish"])
def test_the_sample_shots_scans_are_unchanged_in_effect(shot):
    # their cream paper (0.93 linear) now reads as paper = 1, so the soft edges of the pen
    # lines lose a little. Measured over all 36 drawings: ink area new/old 0.980-0.984, IoU at
    # half coverage 0.962-0.986 (lines 3 px wide: a pixel along an edge is 4 % of it), largest
    # change of a pixel's coverage 0.093
    art = Path(__file__).resolve().parent.parent / "sample_shots" / shot / "art"
    for path in sorted(art.glob("*.png"))[::4]:
        new, old = _old_and_new(path)
        assert 0.97 < new.sum() / old.sum() < 1.0, path.name
        a, b = new > 0.5, old > 0.5
        assert (a & b).sum() / (a | b).sum() > 0.95, path.name
        assert np.abs(new - old).max() < 0.12, path.name


def test_the_scan_node_declares_the_flat_field_and_measured_levels():
    assert ScanNode.version == 2
    params = {p.name: p for p in ScanNode.params}
    assert params["flat_field"].default is True
    assert params["levels"].default == "auto" and params["levels"].choices == ("auto", "manual")
    assert params["ink_width"].default > 10  # wider than the real line art's strokes (10 px)
    assert (params["black_point"].default, params["white_point"].default) == (BLACK_POINT, WHITE_POINT)
