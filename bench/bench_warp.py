"""Speed of the warp (paper §5.3) and accuracy and speed of surface distances, on one core.

Prints vertex-samples per second (vertices x samples x pairs / seconds) of the reference
(float64) and fast (float32) paths of ``warp_screen_points`` on the bent carpet with six
pairs of 256 samples, at 5k, 20k and 80k vertices, and of the fast path with the exact
second stage (``exact=True``; its max |fast-ref| is the stage's own correction); then the surface-distance graph's error
against great-circle distances on a uv-sphere and its time per source.

Run: ``.venv/bin/python bench/bench_warp.py``. Figures are printed, never asserted.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, before numpy loads its BLAS

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from celtex.nodes.surface_distance import surface_distances  # noqa: E402
from celtex.nodes.warp_equations import marker_surface_distances, warp_screen_points  # noqa: E402
from warp_fixtures import bend, carpet, carpet_camera, carpet_curves, grid_surface, marker_pair, sphere  # noqa: E402


def best_of(fn, repeats: int, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        start = clock()
        fn()
        times.append(clock() - start)
    return min(times)


def warp_speed() -> None:
    camera = carpet_camera()
    pairs = [marker_pair(c, camera, lambda xy: bend(xy, camera), samples=256) for c in carpet_curves()]
    samples = sum(len(p.model_xy) for p in pairs)
    print(f"warp_screen_points, bent carpet, {len(pairs)} pairs x 256 samples, world distance, §6.4 on")
    print("(exact: with the second stage of nodes/warp_exact.py; CPU: process time, what one core spent)")
    print(f"{'vertices':>9} {'method':>12} {'seconds':>9} {'Mvertex-samples/s':>18} {'CPU s':>7} {'M/s CPU':>8} "
          f"{'max |fast-ref| px':>18}")
    for side in (70, 141, 282):                       # (side + 1)^2 ≈ 5k, 20k, 80k vertices
        mesh = grid_surface(carpet, side, side)
        xy, _ = camera.project(mesh.points)
        results = {}
        for label, method, exact, repeats in (("reference", "reference", False, 1), ("fast", "fast", False, 3),
                                              ("fast exact", "fast", True, 3)):
            q = []
            run = lambda: q.append(warp_screen_points(xy, mesh.points, pairs, method=method, exact=exact))  # noqa: E731
            seconds = best_of(run, repeats)
            cpu = best_of(run, repeats, clock=time.process_time)
            results[label] = q[-1]
            rate, cpu_rate = (len(xy) * samples / t / 1e6 for t in (seconds, cpu))
            diff = np.abs(results[label] - results["reference"]).max()
            print(f"{len(xy):>9} {label:>12} {seconds:>9.3f} {rate:>18.0f} {cpu:>7.3f} {cpu_rate:>8.0f} {diff:>18.2e}")


def surface_distance_quality() -> None:
    print()
    print("surface_distances on a uv-sphere against great circles (48 random sources, targets > 0.3 rad);")
    print("time per source includes building the graph once")
    print(f"{'vertices':>9} {'radius':>7} {'mean err':>9} {'p99 err':>8} {'max err':>8} {'ms/source':>10}")
    rng = np.random.default_rng(7)
    sources = rng.normal(size=(48, 3))
    sources /= np.linalg.norm(sources, axis=1, keepdims=True)
    for n_lon, n_lat in ((96, 48), (200, 100)):
        mesh = grid_surface(sphere, n_lon, n_lat)
        targets = mesh.points / np.linalg.norm(mesh.points, axis=1, keepdims=True)
        exact = np.arccos(np.clip(sources @ targets.T, -1, 1))
        far = exact > 0.3
        for radius in (1.0, 2.0, 3.0, 4.0):
            result = []
            seconds = best_of(lambda: result.append(surface_distances(mesh.points, mesh.triangles, sources,
                                                                      radius=radius)), 1)
            rel = np.abs(result[-1].to_vertices[far] - exact[far]) / exact[far]
            print(f"{len(mesh.points):>9} {radius:>7.1f} {rel.mean():>9.2%} {np.percentile(rel, 99):>8.2%} "
                  f"{rel.max():>8.2%} {seconds / len(sources) * 1e3:>10.2f}")


def surface_distance_per_frame() -> None:
    camera = carpet_camera()
    pairs = [marker_pair(c, camera, lambda xy: bend(xy, camera), samples=256) for c in carpet_curves()]
    mesh = grid_surface(carpet, 141, 141)
    print()
    print(f"marker_surface_distances for one frame: {len(mesh.points)} vertices, 6 x 256 marker samples")
    for spacing in (0.0, 1.0):
        seconds = best_of(lambda: marker_surface_distances(mesh.points, mesh.triangles, pairs, spacing=spacing), 1)
        print(f"  anchor spacing {spacing:.0f} edge: {seconds:.2f} s")


if __name__ == "__main__":
    warp_speed()
    surface_distance_quality()
    surface_distance_per_frame()
