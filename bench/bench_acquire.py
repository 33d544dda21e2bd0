"""Texture acquisition (§9.3) on a synthetic photograph: the texture read back, against the original.

The photograph is a known texture rendered on the carpet of Figure 3 rolled 1.125 turns, in
perspective (bench/truth_cases.py's curl). The crude model is the same carpet rolled half a
turn; the markers are the photograph's outline and borders paired with the model's through
the same st (tests/truth_markers.py), as an artist would trace them on the photograph. The
model is warped onto them (§5, exact at the markers) and the texture acquired through it;
beside it, the crude model unwarped and the true shape (the yardstick's zero). Printed per
model: the share of the texture seen, and the colour error (mean, p95) against the original
inside the seen region; the texture a smooth pattern (colours 0.1 to 0.9). Not asserted
(tests/test_acquire.py holds the true-shape figures).

    .venv/bin/python bench/bench_acquire.py
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from test_stmap import smooth_texture  # noqa: E402
from truth_cases import curl  # noqa: E402
from truth_markers import truth_marker_pairs  # noqa: E402

from celtex.nodes.acquire import acquire_texture  # noqa: E402
from celtex.nodes.render import TexturedMesh, render_textured  # noqa: E402
from celtex.nodes.uv_render import render_uv_image  # noqa: E402
from celtex.nodes.warp_equations import warp_mesh_points  # noqa: E402

SIZE = 256


def main() -> None:
    case = curl()
    texture = smooth_texture(SIZE)
    rgba, _ = render_textured(TexturedMesh(case.deformed, texture, wrap_u="clamp", wrap_v="clamp"), case.camera)
    photo = np.where(rgba[..., 3:] > 0, rgba[..., :3] / np.maximum(rgba[..., 3:], 1e-9), 0.18)
    pairs = truth_marker_pairs(case.model, case.deformed, render_uv_image(case.deformed, case.camera), case.camera,
                               case.periodic)
    warped = replace(case.model, points=warp_mesh_points(case.model.points, case.camera, pairs,
                                                          triangles=case.model.triangles, exact=True))
    print(f"photograph: {case.about}, {case.camera.width}x{case.camera.height}; texture {SIZE}x{SIZE}; "
          f"{len(pairs)} marker pairs")
    print(f"{'model':<34} {'seen':>6} {'error mean':>11} {'p95':>8}")
    for name, mesh in (("true shape (rolled 1.125)", case.deformed), ("crude, warped (celtex, §5 exact)", warped),
                       ("crude, unwarped (rolled 0.55)", case.model)):
        acquired = acquire_texture(photo, mesh, case.camera, SIZE, SIZE)
        seen = acquired[..., 3] > 0
        error = np.abs(acquired[..., :3] - texture)[seen]
        print(f"{name:<34} {seen.mean():6.1%} {error.mean():11.4f} {np.percentile(error, 95):8.4f}")


if __name__ == "__main__":
    main()
