"""The quality yardstick: texture coordinates against ground truth (paper §3, §5, §6).

    .venv/bin/python bench/quality.py --case curl [--figure bench/results/quality_curl.png]

For a case of truth_cases.py the *drawing* is the deformed model: its uv-image is the truth,
and its silhouette and border markers are the drawing markers, each paired with the
undeformed model's curve through the same st (tests/truth_markers.py), so every method gets
the same, exact correspondences and the figures measure how each fills in between the
markers. The drawing is then textured from the undeformed model by

- ``celtex world`` / ``celtex surface``: warp_mesh_points (§5, §6.4) with world-space or
  surface distance, the warped model rendered z-buffered (forward mapping, §5.3);
- ``TPS``: a thin-plate spline image warp of the undeformed model's uv-image;
- ``Beier-Neely``: field morphing of that uv-image on the markers' polylines.

Inside the drawing's outline (the truth's coverage) it reports the mean and 95th percentile
of |st − st_true| (st units: 0.01 is 1 % of the texture's width), the share of pixels whose
texture comes from the wrong side of a fold — the truth model's face seen at that st faces
the other way (front against back) from the one seen at the true st — and the coverage
error: pixels covered by exactly one of the estimate and the outline, over the outline's
area; and the distance (px, mean and 95th percentile) from the estimate's outline to the
truth's. Prints one JSON line; ``--figure`` also writes the pictures.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.ndimage import binary_erosion, distance_transform_edt  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import image_warps  # noqa: E402
from timing import emit, timed  # noqa: E402
from truth_cases import CASES, TruthCase  # noqa: E402

from truth_markers import truth_marker_pairs  # noqa: E402

from celtex.nodes.uv_render import render_uv_image  # noqa: E402
from celtex.nodes.warp_equations import MarkerPairSamples, warp_mesh_points  # noqa: E402
METHODS = ("celtex world", "celtex surface", "TPS", "Beier-Neely")


def marker_pairs(case: TruthCase, truth: dict) -> list[MarkerPairSamples]:
    """The case's exact marker pairs (tests/truth_markers.py)."""
    return truth_marker_pairs(case.model, case.deformed, truth, case.camera, case.periodic)


def celtex_warp(case: TruthCase, pairs, distance: str) -> dict:
    """The undeformed model warped by §5 (``distance`` "world" or "surface") and its uv-image."""
    warped = warp_mesh_points(case.model.points, case.camera, pairs, triangles=case.model.triangles,
                              distance=distance)
    return render_uv_image(replace(case.model, points=warped), case.camera)


def image_warp(case: TruthCase, pairs, source: dict, method: str) -> dict:
    """Sample the undeformed model's uv-image ``source`` through a 2-D inverse warp."""
    at = image_warps.pixel_centres(case.camera.width, case.camera.height)
    if method == "TPS":
        drawing = np.concatenate([p.drawing_xy[::2] for p in pairs])
        model = np.concatenate([p.model_xy[::2] for p in pairs])
        xy = image_warps.thin_plate_spline(drawing, model, at)
    else:
        dest, src = ([], []), ([], [])
        for p in pairs:
            step = max(1, round(image_warps.BN_SEGMENT_PX / _mean_spacing(p.drawing_xy)))
            for lines, polyline in ((dest, p.drawing_xy), (src, p.model_xy)):
                P, Q = image_warps.feature_lines(polyline, p.closed, step)
                lines[0].append(P)
                lines[1].append(Q)
        xy = image_warps.field_morph(tuple(map(np.concatenate, dest)), tuple(map(np.concatenate, src)), at)
    shape = (case.camera.height, case.camera.width)
    return {name: values.reshape(shape) for name, values in image_warps.sample_nearest(source, xy).items()}


def _mean_spacing(xy: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).mean())


def facing_at(case: TruthCase):
    """A function st (n, 2) -> bool (n,): whether the deformed model's triangle at that st faces
    the camera (its counter-clockwise normal points at the eye)."""
    mesh = case.deformed
    corners = mesh.points[mesh.triangles]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    eye = case.camera.camera_to_world[:3, 3]
    front = np.einsum("tc,tc->t", normal, eye - corners.mean(axis=1)) > 0
    tree = cKDTree(mesh.st[mesh.triangles].mean(axis=1))
    return lambda st: front[tree.query(st)[1]]


def edge_distance(truth_covered: np.ndarray, covered: np.ndarray) -> tuple[float, float]:
    """Mean and 95th percentile distance (px) from the estimate's outline pixels (covered, with
    an uncovered 4-neighbour) to the nearest outline pixel of the truth."""
    def outline(mask):
        return mask & ~binary_erosion(mask, border_value=0)
    mine = outline(covered)
    if not mine.any():
        return float("inf"), float("inf")
    distance = distance_transform_edt(~outline(truth_covered))[mine]
    return float(distance.mean()), float(np.percentile(distance, 95))


def metrics(case: TruthCase, truth: dict, estimate: dict, front) -> tuple[dict, np.ndarray, np.ndarray]:
    """The yardstick's figures, the |Δst| map and the wrong-side map of one estimate."""
    outline, covered = truth["id"] > 0, estimate["id"] > 0
    both = outline & covered
    d = np.stack([estimate["u"] - truth["u"], estimate["v"] - truth["v"]], axis=-1)
    for axis in np.flatnonzero(case.periodic):
        d[..., axis] = (d[..., axis] + 0.5) % 1.0 - 0.5
    error = np.where(both, np.linalg.norm(d, axis=-1), np.nan)
    st_true = np.stack([truth["u"][both], truth["v"][both]], axis=1)
    st_est = np.stack([estimate["u"][both], estimate["v"][both]], axis=1)
    wrong = np.zeros(outline.shape, bool)
    wrong[both] = front(st_true) != front(st_est)
    edge, edge_p95 = edge_distance(outline, covered)
    figures = {
        "st_error_mean": float(np.nanmean(error)), "st_error_p95": float(np.nanpercentile(error, 95)),
        "wrong_side": float(wrong.sum() / both.sum()),
        "coverage_error": float(np.count_nonzero(outline ^ covered) / outline.sum()),
        "edge_distance_mean": edge, "edge_distance_p95": edge_p95,
        "outline_pixels": int(outline.sum()),
    }
    return figures, error, wrong


def st_picture(image: dict) -> np.ndarray:
    """A uv-image as colour: (u, v) in red and green, a 16 x 16 checker in blue, black outside."""
    checker = (np.floor(image["u"] * 16) + np.floor(image["v"] * 16)) % 2
    rgb = np.stack([image["u"] % 1.0, image["v"], 0.25 + 0.5 * checker], axis=-1)
    return np.clip(rgb, 0, 1) * (image["id"] > 0)[..., None]


def figure(path: Path, case: TruthCase, truth: dict, results: dict) -> None:
    """Truth and each method's st (top) and |Δst| with wrong-side pixels in magenta (bottom)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outline = (truth["id"] > 0).astype(float)
    fig, axes = plt.subplots(2, 1 + len(results), figsize=(2.45 * (1 + len(results)), 4.6),
                             layout="constrained")
    axes[0, 0].imshow(st_picture(truth))
    axes[0, 0].set_title("truth (deformed model)")
    axes[1, 0].imshow(st_picture(results.pop("_model")))
    axes[1, 0].set_title("undeformed model")
    for col, (name, (estimate, figures, error, wrong)) in enumerate(results.items(), start=1):
        axes[0, col].imshow(st_picture(estimate))
        axes[0, col].contour(outline, levels=[0.5], colors="w", linewidths=0.6)
        axes[0, col].set_title(name)
        shown = axes[1, col].imshow(np.nan_to_num(error, nan=0.0), vmin=0, vmax=0.1, cmap="viridis")
        axes[1, col].imshow(np.where(wrong[..., None], [1.0, 0.0, 1.0, 1.0], 0.0))
        axes[1, col].contour(outline, levels=[0.5], colors="w", linewidths=0.6)
        axes[1, col].set_title(f"|Δst| mean {figures['st_error_mean']:.3f}, wrong {figures['wrong_side']:.1%}",
                               fontsize=8)
    for ax in axes.ravel():
        ax.set_axis_off()
    fig.colorbar(shown, ax=axes[1, -1], shrink=0.8, label="|Δst|")
    fig.suptitle(f"{case.name}: {case.about}\nbottom: |Δst|, magenta where the texture is from the wrong side of a fold")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=sorted(CASES), required=True)
    parser.add_argument("--figure", type=Path, help="write the pictures to this PNG")
    args = parser.parse_args()
    case = CASES[args.case]()
    truth = render_uv_image(case.deformed, case.camera)
    source = render_uv_image(case.model, case.camera)
    pairs = marker_pairs(case, truth)
    front = facing_at(case)
    results, out = {}, {}
    for method in METHODS:
        run = (lambda m=method: celtex_warp(case, pairs, m.split()[1])) if method.startswith("celtex") \
            else (lambda m=method: image_warp(case, pairs, source, m))
        seconds, estimate = timed(run)
        figures, error, wrong = metrics(case, truth, estimate, front)
        results[method] = (estimate, figures, error, wrong)
        out[method] = {**figures, "seconds": seconds}
    if args.figure:
        figure(args.figure, case, truth, {"_model": source, **results})
    emit({"case": case.name, "about": case.about, "markers": [p.name for p in pairs], "methods": out})


if __name__ == "__main__":
    main()
