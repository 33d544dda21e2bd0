"""Temporal coherence on ground-truth sequences: how much each method's texture swims (issue 13).

    .venv/bin/python bench/coherence.py --sequence ball-bounce [--frames 12]

For every frame of a sequence of truth_cases.py the drawing is the deformed model (its
uv-image the truth) and the crude model is that frame's undeformed one; the exact marker
pairs (tests/truth_markers.py) go to every method of quality.py (celtex's warp, TPS,
Beier-Neely). The slip of the texture at a surface point, estimate minus truth, should not
change from frame to frame when drawing and model move smoothly: tests/temporal_coherence.py
measures that change with the truth's own motion taken out. Prints one JSON line: per
method the mean and 95th percentile of the change inside the outline and along it (st
units), beside each method's mean |Δst| over the frames.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402

import numpy as np  # noqa: E402

from quality import celtex_warp, facing_at, image_warp, marker_pairs, metrics  # noqa: E402  (puts tests/ on sys.path)
from temporal_coherence import FrameST, swim  # noqa: E402
from timing import emit  # noqa: E402
from truth_cases import SEQUENCES  # noqa: E402

from celtex.nodes.uv_render import render_uv_image  # noqa: E402

METHODS = ("celtex world", "TPS", "Beier-Neely")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sequence", choices=sorted(SEQUENCES), required=True)
    parser.add_argument("--frames", type=int, default=12)
    args = parser.parse_args()
    cases = SEQUENCES[args.sequence](args.frames)
    frames = {method: [] for method in METHODS}
    errors = {method: [] for method in METHODS}
    for case in cases:
        truth = render_uv_image(case.deformed, case.camera)
        source = render_uv_image(case.model, case.camera)
        pairs = marker_pairs(case, truth)
        front = facing_at(case)
        for method in METHODS:
            estimate = celtex_warp(case, pairs, "world") if method.startswith("celtex") \
                else image_warp(case, pairs, source, method)
            frames[method].append(FrameST(truth, estimate))
            errors[method].append(metrics(case, truth, estimate, front)[0]["st_error_mean"])
    periodic = cases[0].periodic
    emit({"sequence": args.sequence, "frames": len(cases),
          "methods": {m: {**swim(frames[m], periodic), "st_error_mean": float(np.mean(errors[m]))} for m in METHODS}})


if __name__ == "__main__":
    main()
