"""Synthetic photographs of a known pencil drawing: the truth the scan node's flat field is
measured against (tests/test_scan_paper.py, bench/bench_scan.py).

The drawing is analytic: anti-aliased strokes of several widths (box-filtered coverage of
straight segments and circular arcs), drawn in a pencil-like grey. The photograph lays it on
tinted grey paper with a grain, lights it with a gradient across the sheet and a lens's
vignetting, adds faint graphite smudges, sensor noise and 8-bit sRGB encoding, so every
departure from a clean scan that issue 12 lists is there, each by a known amount.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

#: Stroke widths of the drawing, px (a fine pencil line to a broad one).
WIDTHS = (1.2, 2.0, 3.0, 5.0, 8.0)
#: The pencil's reflectance relative to the paper's (graphite on paper, linear light).
PENCIL = 0.3


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding, written out independently of OCIO."""
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, linear * 12.92, 1.055 * linear ** (1 / 2.4) - 0.055)


def _eight_bit(linear: np.ndarray) -> np.ndarray:
    return (np.round(srgb_encode(linear) * 255) / 255).astype(np.float32)


def _segment_distance(x, y, p0, p1) -> np.ndarray:
    d = p1 - p0
    t = np.clip(((x - p0[0]) * d[0] + (y - p0[1]) * d[1]) / (d @ d), 0, 1)
    return np.hypot(x - (p0[0] + t * d[0]), y - (p0[1] + t * d[1]))


def _arc_distance(x, y, centre, radius, start, stop) -> np.ndarray:
    angle = np.arctan2(y - centre[1], x - centre[0])
    inside = (np.mod(angle - start, 2 * np.pi) <= np.mod(stop - start, 2 * np.pi))
    ring = np.abs(np.hypot(x - centre[0], y - centre[1]) - radius)
    ends = [centre + radius * np.array([np.cos(a), np.sin(a)]) for a in (start, stop)]
    cap = np.minimum(*[np.hypot(x - e[0], y - e[1]) for e in ends])
    return np.where(inside, ring, cap)


def drawing(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Pencil coverage in [0, 1] of a drawing of strokes of every width in :data:`WIDTHS`:
    per width two straight strokes and an arc, placed at random (seeded) over the sheet."""
    height, width = shape
    y, x = np.mgrid[0:height, 0:width] + 0.5
    coverage = np.zeros(shape)
    for stroke_width in WIDTHS:
        for _ in range(2):
            p0, p1 = rng.uniform((20, 20), (width - 20, height - 20), (2, 2))
            distance = _segment_distance(x, y, p0, p1)
            coverage = np.maximum(coverage, np.clip(stroke_width / 2 + 0.5 - distance, 0, 1))
        centre = rng.uniform((0.3 * width, 0.3 * height), (0.7 * width, 0.7 * height))
        radius = rng.uniform(0.1, 0.25) * min(shape)
        start = rng.uniform(0, 2 * np.pi)
        distance = _arc_distance(x, y, centre, radius, start, start + rng.uniform(1.5, 4.0))
        coverage = np.maximum(coverage, np.clip(stroke_width / 2 + 0.5 - distance, 0, 1))
    return coverage


def clean_scan(coverage: np.ndarray) -> np.ndarray:
    """The drawing scanned flat: white paper, even light, no grain, 8-bit sRGB RGB."""
    linear = 1.0 - coverage * (1.0 - PENCIL)
    return np.repeat(_eight_bit(linear)[..., None], 3, axis=2)


def photographed_scan(
    coverage: np.ndarray, rng: np.random.Generator, *,
    paper=(0.60, 0.56, 0.47), light_range=(0.55, 1.0), vignetting=0.35, grain=0.03, noise=0.006,
    smudge=0.02,
) -> np.ndarray:
    """The drawing photographed on tinted paper under uneven light, 8-bit sRGB RGB.

    ``paper`` is the paper's linear reflectance (a warm grey); the light falls linearly across
    the sheet from ``light_range[1]`` to ``light_range[0]`` and the lens darkens the corners by
    ``vignetting`` (cos⁴-like); the paper has a grain of relative deviation ``grain``
    (smoothed over ~1.5 px, as paper fibres and a camera's demosaicing leave it); faint
    graphite smudges darken the paper by up to ``smudge``; the graphite itself varies by 10 %
    (pencil grain); the sensor adds ``noise`` (linear, per channel).
    """
    height, width = coverage.shape
    y, x = np.mgrid[0:height, 0:width] + 0.5
    light = light_range[1] + (light_range[0] - light_range[1]) * (0.6 * x / width + 0.4 * y / height)
    radius = np.hypot(x / width - 0.5, y / height - 0.5) / np.hypot(0.5, 0.5)
    light = light * (1 - vignetting * radius ** 4)
    fibres = ndimage.gaussian_filter(rng.normal(size=coverage.shape), 1.5)
    paper_grain = 1 + grain * fibres / fibres.std()
    smudges = ndimage.gaussian_filter(rng.normal(size=coverage.shape), 12.0)
    paper_grain *= 1 - smudge * np.clip(smudges / smudges.std(), 0, None) / 3
    graphite = ndimage.gaussian_filter(rng.normal(size=coverage.shape), 0.7)
    pencil = PENCIL * (1 + 0.1 * graphite / graphite.std())
    reflectance = paper_grain * (1 - coverage * (1 - pencil))
    linear = light[..., None] * reflectance[..., None] * np.asarray(paper) + rng.normal(0, noise, (height, width, 3))
    return _eight_bit(linear)
