"""The exact warp on the sample shots: the outline targets of issue 13, for the paper's form
(``exact = false``) and celtex's (``exact = true``).

For the ball and the carpet with 0, 1 and 3 §6.3 extra markers (drawn from each shot's own
design, tests/outline_shots.py), rendered through the graph up to the textured layer, it
prints per frame:

- ``edge``: the mean distance (px) from the layer's alpha = 0.5 contour to the drawn ink
  centrelines (the target: within 0.5 px);
- ``samples``: the largest distance (px) from a warped model-marker sample to its drawing
  marker sample (the target: within 0.1 px);
- ``between``: the largest distance (px) from the model markers' points halfway between
  samples, warped, to their drawing markers;
- ``flips``: front-facing triangles (by more than 1°) the warp turns over, summed over the
  frames (as tests/test_warp.py counts them).

Run: ``.venv/bin/python bench/bench_warp_exact_shots.py [--frames 1,4,7,10,12]`` (a few
minutes a shot). Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from outline_shots import edge_distance, rendered_shot, warp_figures  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", default="1,4,7,10,12", help="frames to render (default 1,4,7,10,12)")
    parser.add_argument("--shots", default="ball,carpet")
    args = parser.parse_args()
    frames = [int(f) for f in args.frames.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        for name in args.shots.split(","):
            print(f"{name}, frames {args.frames}")
            print(f"  {'extras':>6} {'exact':>6} {'edge mean px':>13} {'edge max px':>12} "
                  f"{'samples px':>11} {'between px':>11} {'flips':>6}   edge per frame")
            for extras in (0, 1, 3):
                for exact in (False, True):
                    shot = rendered_shot(name, Path(tmp) / f"{name}-{extras}-{exact}", extras=extras, exact=exact,
                                         frames=frames, cache=cache)
                    edges = [edge_distance(shot, name, f) for f in frames]
                    hits = np.array([warp_figures(shot, f, cache, exact=exact) for f in frames])
                    print(f"  {extras:>6} {str(exact).lower():>6} {np.mean(edges):>13.3f} {np.max(edges):>12.3f} "
                          f"{hits[:, 0].max():>11.2e} {hits[:, 1].max():>11.3f} {int(hits[:, 2].sum()):>6d}   "
                          + " ".join(f"{e:.2f}" for e in edges), flush=True)


if __name__ == "__main__":
    main()
