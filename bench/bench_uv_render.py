"""uv_render speed: a ~20k-triangle sphere filling most of the frame, at 512², 1024², 2048².

Prints the median of 5 runs of ``render_uv_image`` (rasterization, read-back, background
fill) per resolution, after one warm-up call that compiles the shader. Not asserted
anywhere; compare figures only between runs on the same machine.

    .venv/bin/python bench/bench_uv_render.py
"""

from __future__ import annotations

import statistics
import time

from celtex.nodes.camera import look_at_camera
from celtex.nodes.gl import gl_context
from celtex.nodes.mesh import uv_sphere
from celtex.nodes.uv_render import render_uv_image


def main() -> None:
    sphere = uv_sphere(1.0, 128, 80)
    info = gl_context().info
    print(f"renderer: {info['GL_RENDERER']} ({info['GL_VERSION']})")
    print(f"mesh: {len(sphere.triangles)} triangles, {len(sphere.points)} vertices")
    for size in (512, 1024, 2048):
        camera = look_at_camera((0, 0, 3.2), (0, 0, 0), vertical_fov_deg=40, width=size, height=size)
        render_uv_image(sphere, camera)
        times = []
        for _ in range(5):
            start = time.perf_counter()
            render_uv_image(sphere, camera)
            times.append(time.perf_counter() - start)
        print(f"{size:>5}²: median {statistics.median(times) * 1e3:8.1f} ms  (min {min(times) * 1e3:.1f}, max {max(times) * 1e3:.1f})")


if __name__ == "__main__":
    main()
