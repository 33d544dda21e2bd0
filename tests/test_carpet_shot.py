"""The carpet sample shot end to end (paper §7, Figure 14): real nodes, real files.

One render from a clean cache (480 x 360) of the frames whose pictures the tests measure —
the first, the last and the two where the head looks furthest round — serves every test;
the marker pairs of every frame are checked on the model and drawing markers alone, pulled
from the graph as `celtex markers` does. The truths are the shot's own design in
sample_shots/carpet/make_shot.py — the ink centrelines of the drawn carpet and the features
its model is built to show — not the code's output.
"""

import contextlib
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd
from scipy.spatial import cKDTree

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import pull
from celtex.graph.shot import load_shot
from celtex.nodes.imageio import read_image
from celtex.nodes.markers_layer import MARKERS_ROOT, read_markers, read_pairs, select_model_marker
from celtex.nodes.mesh import grid_patch
from celtex.nodes.uv_render import render_uv_image

from sample_shots import Distances, add_output, alpha_edge, copy_sample_shot, load_design

make_shot = load_design("carpet")  # the shot's own design: the drawn carpet's ink lines per frame

FRAMES = list(make_shot.FRAMES)


RENDERED = [1, 7, 10, 12]  # the first and last frames, and the two where the head looks furthest round


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A copy of the carpet shot, its render layer also written per frame, rendered on
    :data:`RENDERED` from a clean cache: (shot, --explain rows)."""
    shot = copy_sample_shot("carpet", tmp_path_factory.mktemp("carpet"))
    add_output(shot, "Layer", "/Graph/Render.outputs:beauty", "render/layers/carpet.####.exr")
    out = shot.parent / "explain.txt"  # the CLI prints its explanation; a module fixture has no capsys
    with open(out, "w") as stream, contextlib.redirect_stdout(stream):
        code = main(["render", str(shot), "--frames", ",".join(map(str, RENDERED)), "--explain", "--quiet",
                     "--workers", "2"])
    assert code == 0, out.read_text()
    rows = re.findall(r"^frame +(\d+) +/Graph/(\w+) +(\w+)", out.read_text(), flags=re.M)
    return shot, {(int(f), n): s for f, n, s in rows}


def markers_files(shot: Path, node: str) -> dict[int, Path]:
    """Each frame's markers layer made by ``node``, pulled through the shot's cache (computed
    where the render did not reach)."""
    cache, loaded = Cache(shot.parent / ".celtex" / "cache"), load_shot(shot)
    return {f: pull(loaded, f, cache, [node])[0][node].files["markers"] for f in FRAMES}


def test_first_and_last_frames_render_from_a_clean_cache(rendered):
    shot, statuses = rendered
    for frame in (FRAMES[0], FRAMES[-1]):
        done = {n: s for (f, n), s in statuses.items() if f == frame}
        assert set(done) >= {"Scan", "UvRender", "Silhouette", "FitModel", "Ghostbust", "Trace", "FitDrawing",
                             "Warp", "Render", "Composite"}
        assert all(s == "computed" for s in done.values()), done
        preview = read_image(shot.parent / "render" / f"carpet.{frame:04d}.png")
        assert preview.pixels.shape == (360, 480, 4)
        assert (shot.parent / "render" / f"carpet.{frame:04d}.exr").exists()


def test_every_frames_marker_pairs_find_the_model_features_they_name(rendered):
    """Six to eight pairs a frame (the four borders, the upper and lower silhouettes, the
    head's sides where they show as pieces of their own), each naming a model marker that is there on its frame and
    is the feature the shot means: the u borders' pieces from the front edge and on the
    head, the fold over the head above the lip's foot."""
    shot, _ = rendered
    stage = Usd.Stage.Open(str(shot))
    model_files = markers_files(shot, "/Graph/Ghostbust")
    drawing_files = markers_files(shot, "/Graph/FitDrawing")
    for frame in FRAMES:
        markers = read_markers(Usd.Stage.Open(str(model_files[frame])), MARKERS_ROOT)
        drawn = {m.label for m in read_markers(Usd.Stage.Open(str(drawing_files[frame])), MARKERS_ROOT)}
        pairs = {p.name: p for p in read_pairs(stage, "/Markers/Pairs", frame)}
        assert {"front", "left", "right", "tip", "head", "lip"} <= set(pairs), (frame, sorted(pairs))
        t = np.linspace(0.0, 1.0, 200)
        st = {}
        for name, spec in pairs.items():
            assert spec.drawing in drawn, (frame, name)
            st[name] = select_model_marker(markers, spec.model, frame).evaluate_st(t)
        assert np.ptp(st["front"][:, 0]) > 0.9 and np.all(st["front"][:, 1] < 0.02)
        assert np.all(st["tip"][:, 1] > 0.98)
        for side, u in (("left", 0.0), ("right", 1.0)):
            assert np.all(np.abs(st[side][:, 0] - u) < 0.02) and st[side][:, 1].min() < 0.03, (frame, side)
            if f"{side}_head" in pairs:
                assert st[f"{side}_head"][:, 1].min() > 0.6, (frame, side)  # on the head, past the rise
        for name in ("head", "lip"):
            assert np.ptp(st[name][:, 0]) > 0.8, (frame, name)  # across the carpet's width
        assert np.median(st["head"][:, 1]) + 0.1 < np.median(st["lip"][:, 1]), frame


def _designed_outline(frame: int) -> np.ndarray:
    """The drawn carpet's outline at a frame: the alpha = 0.5 contour of its designed
    surface (make_shot's drawn pose) rasterized, as the shot's design finds what is visible."""
    pose = make_shot.drawn_pose(frame)
    grid = grid_patch(1.0, 1.0, 96, 480)
    covered = render_uv_image(replace(grid, points=make_shot.surface(pose, grid.st)), make_shot.camera())["id"] > 0
    return alpha_edge(covered.astype(np.float32))


def test_the_rendered_layers_alpha_edge_lies_on_that_frame_s_drawn_ink(rendered):
    """The layer's alpha = 0.5 contour against the ink centrelines the shot designed for that
    frame (make_shot.ink_lines: the drawn carpet's visible feature curves, wobble and all),
    both ways: every edge point to its nearest ink, and every ink point on the drawn
    carpet's outline (within 1.5 px of it; the head's and lip's lines lie inside) to the
    nearest edge; mean, 95th percentile and worst point, on the first and last frames and
    the two where the head looks furthest round."""
    shot, _ = rendered
    scores = {}
    for frame in RENDERED:
        edge = alpha_edge(read_image(shot.parent / "render" / "layers" / f"carpet.{frame:04d}.exr").channel("A"))
        ink = np.concatenate([xy for xy, _ in make_shot.ink_lines(frame)])
        on_outline = ink[cKDTree(_designed_outline(frame)).query(ink)[0] < 1.5]
        assert len(on_outline) > 1500, frame
        scores[frame] = Distances.of(edge, ink), Distances.of(on_outline, edge)
        assert Distances.of(edge, np.concatenate([xy for xy, _ in make_shot.ink_lines(1 if frame != 1 else 12)])).p95 > 20
    print("alpha edge -> drawn ink, and the drawn outline's ink -> alpha edge (px):",
          {f: tuple(map(str, s)) for f, s in scores.items()})
    for frame, (to_ink, to_edge) in scores.items():
        # measured over the four frames: edge -> ink mean at most 0.94, p95 2.41, max 4.47;
        # outline ink -> edge mean at most 1.12, p95 2.97, max 4.60
        assert to_ink.within(1.5, 3.5, 6.5), (frame, str(to_ink))
        assert to_edge.within(1.6, 4.0, 6.5), (frame, str(to_edge))
