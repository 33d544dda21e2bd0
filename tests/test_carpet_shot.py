"""The carpet sample shot end to end (paper §7, Figure 14): real nodes, real files.

One render of the whole shot (12 frames, 480 x 360) from a clean cache serves every test;
the truths are the shot's own design in sample_shots/carpet/make_shot.py — the ink
centrelines of the drawn carpet and the features its model is built to show — not the
code's output.
"""

import contextlib
import re
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd
from scipy.spatial import cKDTree

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import make_plan
from celtex.graph.shot import load_shot
from celtex.nodes.imageio import read_image
from celtex.nodes.markers_layer import MARKERS_ROOT, read_markers, read_pairs, select_model_marker

from sample_shots import copy_sample_shot, load_design
from test_ball_shot import alpha_edge

make_shot = load_design("carpet")  # the shot's own design: the drawn carpet's ink lines per frame

FRAMES = list(make_shot.FRAMES)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A copy of the carpet shot rendered once from a clean cache: (shot, --explain rows)."""
    shot = copy_sample_shot("carpet", tmp_path_factory.mktemp("carpet"))
    out = shot.parent / "explain.txt"  # the CLI prints its explanation; a module fixture has no capsys
    with open(out, "w") as stream, contextlib.redirect_stdout(stream):
        code = main(["render", str(shot), "--explain", "--quiet", "--workers", "2"])
    assert code == 0, out.read_text()
    rows = re.findall(r"^frame +(\d+) +/Graph/(\w+) +(\w+)", out.read_text(), flags=re.M)
    return shot, {(int(f), n): s for f, n, s in rows}


def outputs(shot: Path, node: str, output: str, extension: str) -> dict[int, Path]:
    """Each frame's cached file of one node output, found through the shot's plan keys."""
    cache, loaded = Cache(shot.parent / ".celtex" / "cache"), load_shot(shot)
    plan = make_plan(loaded, FRAMES, cache)
    folder = cache.folder(loaded.nodes[node].type.name)
    return {f: folder / f"{plan.keys[f][node]}.{output}.{extension}" for f in FRAMES}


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
    model_files = outputs(shot, "/Graph/Ghostbust", "markers", "usda")
    drawing_files = outputs(shot, "/Graph/FitDrawing", "markers", "usda")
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


def test_the_rendered_layers_alpha_edge_lies_on_the_drawn_ink(rendered):
    """Mean distance from the layer's alpha = 0.5 contour to the nearest ink centreline the
    shot designed (make_shot.ink_lines: the drawn carpet's visible feature curves, wobble
    and all), on the first and last frames and the two where the head looks furthest round."""
    shot, _ = rendered
    layers = outputs(shot, "/Graph/Render", "beauty", "exr")
    distances = {}
    for frame in (1, 7, 10, 12):
        edge = alpha_edge(read_image(layers[frame]).channel("A"))
        ink = np.concatenate([xy for xy, _ in make_shot.ink_lines(frame)])
        distances[frame] = float(cKDTree(ink).query(edge)[0].mean())
    print("mean distance of the alpha edge to the drawn ink centrelines (px):",
          {f: round(d, 2) for f, d in distances.items()})
    assert max(distances.values()) < 1.5, distances
