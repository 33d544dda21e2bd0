"""Per-stage timings of one frame (paper §3 (c)–(f)) on the bench carpet, in this process.

    .venv/bin/python bench/stages.py --size 1024 --triangles 20000 [--repeats 3]

Runs the library functions of every stage in the order the standard graph does — uv_render,
silhouette (find_chains), fit (model chains and traced strokes), ghostbust, trace, warp
(world distance), render (4x4 supersampled), composite — ``repeats`` times after one
warm-up pass (shader compilation, first-touch allocation), and prints one JSON line: per
stage the median, min and max seconds, plus the sizes the figures depend on (vertices,
marker samples, chain edges, control points) and the warp's vertex-samples per second.
Single-threaded BLAS, so the figure is per core.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core, before numpy loads its BLAS

import argparse  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import scenes  # noqa: E402  (also puts tests/ on sys.path)
from timing import emit, spread, timed  # noqa: E402

from celtex.nodes.composite import composite_frame, preview  # noqa: E402
from celtex.nodes.fit import fit_chain, fit_trace  # noqa: E402
from celtex.nodes.ghostbust import ghostbust  # noqa: E402
from celtex.nodes.imageio import write_png8  # noqa: E402
from celtex.nodes.markers_layer import PairSpec  # noqa: E402
from celtex.nodes.mesh import border_labels  # noqa: E402
from celtex.nodes.render import TexturedMesh, render_textured  # noqa: E402
from celtex.nodes.silhouette import find_chains  # noqa: E402
from celtex.nodes.trace import scissors_cost, trace_stroke  # noqa: E402
from celtex.nodes.uv_render import render_uv_image  # noqa: E402
from celtex.nodes.warp_equations import warp_mesh_points  # noqa: E402
from celtex.nodes.warp_pairs import pair_samples  # noqa: E402

STAGES = ("uv_render", "silhouette", "fit", "ghostbust", "trace", "warp", "render", "composite")
SAMPLES = 256  # per marker, the warp node's default
MIN_TRACED_PX = 24.0


def one_frame(mesh, camera, texture, plate) -> tuple[dict[str, float], dict[str, int], np.ndarray]:
    """Run every stage once; seconds per stage, the sizes of what each produced, the frame.
    The strokes' jitter is seeded, so every pass does the same work."""
    rng = np.random.default_rng(8)
    t = {}
    borders = border_labels(mesh)
    t["uv_render"], uv = timed(lambda: render_uv_image(mesh, camera))
    t["silhouette"], chains = timed(lambda: find_chains(uv, borders=borders))
    fit_model, markers = timed(lambda: [fit_chain(c) for c in chains])
    t["ghostbust"], markers = timed(lambda: ghostbust(markers))

    # the drawing (not timed): the bent markers, inked, and rough strokes over those an
    # artist would trace (a few pixels of marker are not worth a stroke)
    markers = [m for m in markers if m.length() >= MIN_TRACED_PX]
    shape = (camera.height, camera.width)
    drawn = [scenes.drawn_curve(m, camera) for m in markers]
    coverage = scenes.ink_coverage(drawn, shape)
    strokes = [scenes.rough_stroke(c, shape, rng) for c in drawn]

    def trace_all():
        cost = scissors_cost(coverage)
        return [trace_stroke(coverage, s, cost=cost).chain for s in strokes]

    t["trace"], traced = timed(trace_all)
    fit_drawing, drawing = timed(lambda: [fit_trace(c) for c in traced])
    t["fit"] = fit_model + fit_drawing
    specs = [PairSpec(f"pair{k}", m.label, f"stroke{k}", 1.0) for k, m in enumerate(markers)]
    pairs = [pair_samples(s, m, d, samples=SAMPLES, periodic=(False, False))[0]
             for s, m, d in zip(specs, markers, drawing)]
    t["warp"], warped = timed(lambda: warp_mesh_points(mesh.points, camera, pairs))
    layer = TexturedMesh(replace(mesh, points=warped), texture)
    t["render"], (rgba, depth) = timed(lambda: render_textured(layer, camera, supersample=4))
    ink = np.concatenate([np.zeros(shape + (3,), np.float32), coverage[..., None]], axis=2)
    t["composite"], frame = timed(lambda: composite_frame(plate, [(rgba, depth)], ink))
    sizes = {"vertices": len(mesh.points), "triangles": len(mesh.triangles), "markers": len(markers),
             "marker_samples": SAMPLES * len(pairs), "chain_points": sum(len(c.xy) for c in chains),
             "control_points": sum(m.n_control for m in markers) + sum(d.n_control for d in drawing)}
    return t, sizes, frame


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, required=True, help="image width and height (px)")
    parser.add_argument("--triangles", type=int, required=True, help="about this many model triangles")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--picture", type=Path, help="write the last composited frame here (display PNG)")
    args = parser.parse_args()
    mesh, camera = scenes.carpet(args.triangles), scenes.camera(args.size)
    texture = scenes.checker_texture()
    plate = np.full((args.size, args.size, 3), 0.18, np.float32)
    one_frame(mesh, camera, texture, plate)  # warm-up
    runs = [one_frame(mesh, camera, texture, plate) for _ in range(args.repeats)]
    sizes = runs[-1][1]
    if args.picture:
        write_png8(args.picture, preview(runs[-1][2]))
    stages = {name: spread([r[0][name] for r in runs]) for name in STAGES}
    rate = sizes["vertices"] * sizes["marker_samples"] / stages["warp"]["median"]
    emit({"size": args.size, "triangles_asked": args.triangles, **sizes, "stages": stages,
          "warp_vertex_samples_per_s": rate})


if __name__ == "__main__":
    main()
