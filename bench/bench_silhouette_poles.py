"""Silhouettes of plain grid spheres with ring-of-repeated-point poles (issue 12 item 8),
every 3 degrees of pole tilt from 0 (both poles on the outline) to 90 (one facing the camera).

    .venv/bin/python bench/bench_silhouette_poles.py

For each mesh resolution, shape (sphere and two ellipsoids) and view (512 px close and far,
160 px), counts the tilts where the mesh has a border kind (it should have none) or where
find_chains does not give exactly one closed silhouette, and lists those tilts.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from test_mesh_hygiene import grid_sphere  # noqa: E402

from celtex.nodes.camera import look_at_camera  # noqa: E402
from celtex.nodes.mesh import border_labels  # noqa: E402
from celtex.nodes.silhouette import find_chains  # noqa: E402
from celtex.nodes.uv_render import render_uv_image  # noqa: E402

RESOLUTIONS = ((16, 8), (24, 12), (32, 16), (48, 24))
SHAPES = ((1, 1, 1), (1.5, 0.7, 0.9), (0.7, 1.5, 0.9))
VIEWS = ((8, 512), (8, 160), (20, 512))  # (camera distance, image size)
TILTS = range(0, 91, 3)


def main() -> None:
    total = failed = 0
    for (n_u, n_v), radii, (distance, size) in itertools.product(RESOLUTIONS, SHAPES, VIEWS):
        camera = look_at_camera((0, 0, distance), (0, 0, 0), vertical_fov_deg=30, width=size, height=size)
        bad = []
        for tilt in TILTS:
            sphere = grid_sphere(n_u, n_v, tilt_deg=tilt, radii=radii)
            borders = border_labels(sphere)
            chains = find_chains(render_uv_image(sphere, camera), periodic=(True, False), borders=borders)
            if borders or [(c.label, c.closed) for c in chains] != [("silhouette", True)]:
                bad.append(tilt)
        total += len(TILTS)
        failed += len(bad)
        print(f"{n_u:>3}x{n_v:<3} radii {radii!s:<16} distance {distance:>3} {size:>4} px: "
              f"{len(TILTS) - len(bad):>3}/{len(TILTS)} closed{'  open at ' + str(bad) if bad else ''}")
    print(f"all: {total - failed}/{total} views with one closed silhouette and no border")


if __name__ == "__main__":
    main()
