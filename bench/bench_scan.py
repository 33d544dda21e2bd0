"""Scan quality and speed (issue 12 item 10): the flat field and measured levels against
synthetic photographs of a known pencil drawing, and against the fixed default levels on the
real line art and the sample shots' drawings.

    .venv/bin/python bench/bench_scan.py

Prints, per photographic condition (tests/photographed_scans.py), the share of paper pixels
read as ink (any coverage, more than 2 px from a stroke) and the ink area against the clean
scan's and the drawing's own; then per real drawing the ink area and the IoU at half coverage
of the new defaults against the old fixed levels (0.05, 0.7, no flat field), and the largest
change of a pixel's coverage; then the time of one matte, new and old, at three sizes.
Compare timings only between runs on one machine.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

from photographed_scans import clean_scan, drawing, photographed_scan  # noqa: E402

from celtex.nodes.imageio import read_image  # noqa: E402
from celtex.nodes.scan import BLACK_POINT, WHITE_POINT, ink_matte  # noqa: E402

SRGB = "sRGB Encoded Rec.709 (sRGB)"
TESTDATA = HERE.parent.parent / "shared" / "testdata" / "lineart" / "jostc"
CONDITIONS = {
    "uneven light (0.55-1, vignette 0.35, grain 3 %)": dict(),
    "dark corners (0.3-1, vignette 0.6)": dict(light_range=(0.3, 1.0), vignetting=0.6),
    "coarse grain (6 %, noise 1.5 %), dark corners": dict(grain=0.06, noise=0.015, light_range=(0.3, 1.0),
                                                          vignetting=0.6),
    "white paper, even light, grain 3 %": dict(paper=(0.9, 0.9, 0.9), light_range=(1.0, 1.0), vignetting=0.0),
}


def old_levels(pixels, colourspace):
    return ink_matte(pixels, colourspace=colourspace, black_point=BLACK_POINT, white_point=WHITE_POINT,
                     flat_field=False)[..., 3]


def synthetic() -> None:
    print("photographed pencil drawings, 480x640, seeds 1-3 (min .. max):")
    print(f"  {'condition':<50} {'paper as ink':>13} {'area/clean':>16} {'area/drawing':>16} {'old: paper as ink':>18}")
    for name, condition in CONDITIONS.items():
        rows = []
        for seed in (1, 2, 3):
            rng = np.random.default_rng(seed)
            truth = drawing((480, 640), rng)
            photo = photographed_scan(truth, rng, **condition)
            paper = ndimage.distance_transform_edt(truth == 0) > 2
            new = ink_matte(photo, colourspace=SRGB)[..., 3]
            clean = ink_matte(clean_scan(truth), colourspace=SRGB)[..., 3]
            old = old_levels(photo, SRGB)
            rows.append((np.mean(new[paper] > 0), new.sum() / clean.sum() - 1, new.sum() / truth.sum() - 1,
                         np.mean(old[paper] > 0)))
        lo, hi = np.min(rows, axis=0), np.max(rows, axis=0)
        print(f"  {name:<50} {lo[0]:6.3%}..{hi[0]:.3%} {lo[1]:+7.2%}..{hi[1]:+.2%} {lo[2]:+7.2%}..{hi[2]:+.2%}"
              f" {lo[3]:8.1%}..{hi[3]:.1%}")


def real() -> None:
    print("real drawings: new defaults against the old fixed levels")
    files = sorted(TESTDATA.glob("*.png")) + sorted((TESTDATA / "rough").glob("*.png"))
    files += sorted((HERE.parent / "sample_shots").glob("*/art/*.png"))
    if not TESTDATA.is_dir():
        print(f"  ({TESTDATA} not found: sample shots only)")
    print(f"  {'drawing':<22} {'area new/old':>12} {'IoU at 0.5':>10} {'max change':>10}")
    for path in files:
        image = read_image(path)
        new = ink_matte(image.pixels, colourspace=image.colourspace)[..., 3]
        old = old_levels(image.pixels, image.colourspace)
        a, b = new > 0.5, old > 0.5
        print(f"  {path.parts[-3] + '/' + path.name if path.parent.name == 'art' else path.parent.name + '/' + path.name:<22} {new.sum() / old.sum():12.3f} "
              f"{(a & b).sum() / (a | b).sum():10.3f} {np.abs(new - old).max():10.3f}")


def speed() -> None:
    print("one matte (median of 5 after a warm-up), new defaults / old fixed levels:")
    for size in (480, 1024, 2048):
        rng = np.random.default_rng(1)
        scan = photographed_scan(drawing((size, size), rng), rng)
        times = {}
        for label, make in (("new", lambda: ink_matte(scan, colourspace=SRGB)), ("old", lambda: old_levels(scan, SRGB))):
            make()
            runs = []
            for _ in range(5):
                start = time.perf_counter()
                make()
                runs.append(time.perf_counter() - start)
            times[label] = statistics.median(runs)
        print(f"  {size:>5}²: new {times['new'] * 1e3:8.1f} ms, old {times['old'] * 1e3:7.1f} ms, "
              f"ratio {times['new'] / times['old']:.1f}")


if __name__ == "__main__":
    synthetic()
    real()
    speed()
