"""Silhouette detection + curve fitting time at 512², 1024², 2048² (paper §4.1–4.2).

Prints the median of 5 runs of ``find_chains`` and of fitting every chain, on a uv-image of
a sphere ray cast analytically (tests/analytic_surfaces.py), on one core. Aim: 2048² under
1 s for detection + fit. Nothing is asserted.

    OMP_NUM_THREADS=1 .venv/bin/python bench/bench_silhouette_fit.py
"""

import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import numpy as np  # noqa: E402
from analytic_surfaces import Sphere, render_uv_image  # noqa: E402

from celtex.nodes.camera import look_at_camera  # noqa: E402
from celtex.nodes.fit import fit_chain  # noqa: E402
from celtex.nodes.silhouette import find_chains  # noqa: E402

REPEATS = 5


def median_time(fn) -> tuple[float, object]:
    times, result = [], None
    for _ in range(REPEATS):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


def main() -> None:
    eye = np.array([0.0, -6.0, 3.5]) / np.linalg.norm([0.0, -6.0, 3.5]) * 4.8
    sphere = Sphere((0, 0, 0), 1.0)
    print(f"{'size':>6} {'edges':>7} {'ctrl':>5} {'silhouette s':>13} {'fit s':>8} {'total s':>8}")
    for size in (512, 1024, 2048):
        camera = look_at_camera(eye, (0, 0, 0), (0, 0, 1), vertical_fov_deg=40, width=size, height=size)
        uv = render_uv_image(camera, [sphere])
        t_detect, chains = median_time(lambda: find_chains(uv, periodic=sphere.periodic, borders=()))
        t_fit, markers = median_time(lambda: [fit_chain(c, periodic=sphere.periodic) for c in chains])
        edges = sum(len(c.xy) for c in chains)
        ctrl = sum(m.n_control for m in markers)
        print(f"{size:>5}² {edges:>7} {ctrl:>5} {t_detect:>13.3f} {t_fit:>8.3f} {t_detect + t_fit:>8.3f}")


if __name__ == "__main__":
    main()
