"""The ball sample shot end to end (paper §7, Figure 11): real nodes, real files."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom
from scipy.spatial import cKDTree

from sample_shots import copy_sample_shot, load_design

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import make_plan
from celtex.graph.shot import load_shot
from celtex.nodes.imageio import read_image

make_shot = load_design("ball")  # the shot's own design: the drawn outline per frame


@pytest.fixture
def ball(tmp_path) -> Path:
    """A private copy of the ball shot."""
    return copy_sample_shot("ball", tmp_path)


def explain(shot: Path, capsys, frames: str) -> dict[tuple[int, str], str]:
    capsys.readouterr()
    assert main(["render", str(shot), "--frames", frames, "--explain", "--quiet"]) == 0
    rows = re.findall(r"^frame +(\d+) +/Graph/(\w+) +(\w+)", capsys.readouterr().out, flags=re.M)
    return {(int(f), n): s for f, n, s in rows}


def alpha_edge(alpha: np.ndarray) -> np.ndarray:
    """Image-space points where alpha crosses 0.5 between 4-neighbours (linear interpolation)."""
    points = []
    for axis in (0, 1):
        a0 = alpha[:-1, :] if axis == 0 else alpha[:, :-1]
        a1 = alpha[1:, :] if axis == 0 else alpha[:, 1:]
        rows, cols = np.nonzero((a0 - 0.5) * (a1 - 0.5) < 0)
        t = (0.5 - a0[rows, cols]) / (a1[rows, cols] - a0[rows, cols])
        x = cols + 0.5 + (t if axis == 1 else 0)
        y = rows + 0.5 + (t if axis == 0 else 0)
        points.append(np.stack([x, y], axis=1))
    return np.concatenate(points)


def test_first_and_last_frames_render_and_the_texture_sits_on_the_drawn_outline(ball, capsys):
    statuses = explain(ball, capsys, "1,12")
    assert all(s == "computed" for s in statuses.values()) and len(statuses) == 24  # 12 nodes, 2 frames
    cache = ball.parent / ".celtex" / "cache"
    for frame in (1, 12):
        preview = read_image(ball.parent / "render" / f"ball.{frame:04d}.png")
        assert preview.pixels.shape == (320, 480, 4)
    layers = sorted((cache / "render").glob("*.beauty.exr"))
    assert len(layers) == 2
    distances = []
    for path in layers:
        image = read_image(path)
        edge = alpha_edge(image.channel("A"))
        # which frame: the drawn outline that the edge lies nearest to
        best = min((cKDTree(make_shot.outline(f, n=4000)).query(edge)[0].mean(), f) for f in (1, 12))
        distances.append(best[0])
    print("mean distance of the alpha edge to the drawn outline (px):", distances)
    assert max(distances) < 1.5, distances  # mean px from the alpha = 0.5 contour to the drawn centreline


def test_second_render_computes_nothing_and_one_stroke_edit_recomputes_only_its_frame(ball, capsys):
    explain(ball, capsys, "1-3")
    assert all(s == "found" for s in explain(ball, capsys, "1-3").values())
    markers = Usd.Stage.Open(str(ball.parent / "markers.usda"))
    points = UsdGeom.BasisCurves.Get(markers, "/Markers/Strokes/outline").GetPointsAttr()
    moved = [Gf.Vec3f(p[0] + 1.0, p[1], 0.0) for p in points.Get(2)]
    points.Set(moved, 2)
    markers.GetRootLayer().Save()
    statuses = explain(ball, capsys, "1-3")
    recomputed = {k for k, s in statuses.items() if s == "computed"}
    assert recomputed == {(2, n) for n in ("Trace", "FitDrawing", "Warp", "Render", "Composite", "Preview", "ContactRow")}


def test_a_preview_view_recomputes_only_the_preview_never_the_scene_linear_frame(ball, capsys):
    explain(ball, capsys, "1")
    frame_exr = (ball.parent / "render" / "ball.0001.exr").read_bytes()
    png = (ball.parent / "render" / "ball.0001.png").read_bytes()
    before = make_plan(load_shot(ball), [1], Cache(ball.parent / ".celtex" / "cache")).keys[1]
    text = ball.read_text()
    ball.write_text(text.replace('over "Graph"\n{\n', 'over "Graph"\n{\n    over "Preview"\n    {\n'
                                 '        string inputs:view = "ACES 1.0 - SDR Video"\n    }\n', 1))
    statuses = explain(ball, capsys, "1")
    assert {k for k, s in statuses.items() if s == "computed"} == {(1, "Preview")}
    after = make_plan(load_shot(ball), [1], Cache(ball.parent / ".celtex" / "cache")).keys[1]
    assert {n for n in before if before[n] != after[n]} == {"/Graph/Preview"}  # the frame's key, the row's: unchanged
    assert (ball.parent / "render" / "ball.0001.exr").read_bytes() == frame_exr
    assert (ball.parent / "render" / "ball.0001.png").read_bytes() != png  # tone-mapped now


def test_a_damaged_scan_fails_its_frame_naming_node_frame_and_file(ball, capsys, testdata):
    damaged = sorted((testdata / "exr" / "damaged").glob("*.exr"))[0]
    shutil.copy(damaged, ball.parent / "art" / "0002.png")
    capsys.readouterr()
    assert main(["render", str(ball), "--frames", "1-2", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "node /Graph/Scan (scan) failed at frame 2 reading" in err and "0002.png" in err
    assert (ball.parent / "render" / "ball.0001.exr").exists()


def test_the_contact_sheet_stacks_one_row_per_rendered_frame(ball, capsys):
    assert main(["render", str(ball), "--frames", "1-2", "--quiet"]) == 0
    sheet = read_image(ball.parent / "render" / "ball_contact_sheet.png")
    assert sheet.pixels.shape[:2] == (2 * 320, 4 * 480 + 3 * 4)  # two rows of four panels and their gaps
    assert "once per shot: " in capsys.readouterr().out
    assert main(["render", str(ball), "--frames", "3", "--quiet"]) == 0  # frames 1-2 are in the cache
    assert read_image(ball.parent / "render" / "ball_contact_sheet.png").pixels.shape[0] == 3 * 320
