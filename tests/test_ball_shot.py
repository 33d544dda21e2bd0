"""The ball sample shot end to end (paper §7, Figure 11): real nodes, real files."""

import contextlib
import io
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom
from scipy.spatial import cKDTree

from sample_shots import Distances, add_output, alpha_edge, away_from, copy_sample_shot, inside, load_design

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


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> tuple[Path, dict[tuple[int, str], str]]:
    """A copy of the ball shot, its render layer also written per frame, with frames 1 and
    12 rendered from a clean cache: (shot, --explain rows)."""
    ball = copy_sample_shot("ball", tmp_path_factory.mktemp("ball"))
    add_output(ball, "Layer", "/Graph/Render.outputs:beauty", "render/layers/ball.####.exr")
    out = io.StringIO()  # the CLI prints its explanation; a module fixture has no capsys
    with contextlib.redirect_stdout(out):
        assert main(["render", str(ball), "--frames", "1,12", "--explain", "--quiet"]) == 0
    rows = re.findall(r"^frame +(\d+) +/Graph/(\w+) +(\w+)", out.getvalue(), flags=re.M)
    return ball, {(int(f), n): s for f, n, s in rows}


def test_first_and_last_frames_render_and_the_texture_sits_on_that_frame_s_drawn_outline(rendered):
    """Each frame's rendered layer against the outline designed for that very frame, both
    ways (the layer's alpha = 0.5 contour to the drawn centreline, and back), on the mean,
    the 95th percentile and the worst point: a frame mix-up, or a tenth of the outline
    12 px off, fails."""
    ball, statuses = rendered
    assert all(s == "computed" for s in statuses.values()) and len(statuses) == 24  # 12 nodes, 2 frames
    scores = {}
    for frame in (1, 12):
        edge = alpha_edge(read_image(ball.parent / "render" / "layers" / f"ball.{frame:04d}.exr").channel("A"))
        outline = make_shot.outline(frame, n=4000)
        scores[frame] = Distances.of(edge, outline), Distances.of(outline, edge)
        assert Distances.of(edge, make_shot.outline(13 - frame, n=4000)).mean > 100  # the other frame: far off
        # a tenth of the outline 12 px off (outwards from the ball's centre) fails both ways
        off = edge.copy()
        part = np.argsort(np.arctan2(*(edge - edge.mean(axis=0)).T))[: len(edge) // 10]
        off[part] += 12.0 * (off[part] - edge.mean(axis=0)) / np.linalg.norm(off[part] - edge.mean(axis=0), axis=1)[:, None]
        assert not Distances.of(off, outline).within(0.6, 1.0, 1.5) and not Distances.of(outline, off).within(0.6, 1.0, 1.5)
    print("alpha edge -> drawn outline, and back (px):", {f: tuple(map(str, s)) for f, s in scores.items()})
    for frame, (to_outline, to_edge) in scores.items():
        # measured: edge -> outline mean 0.15 / 0.10, p95 0.39 / 0.22, max 0.52 / 0.32 (frames 1 / 12);
        # outline -> edge mean 0.31 / 0.27, p95 0.55 / 0.50, max 0.71 / 0.65
        assert to_outline.within(0.6, 1.0, 1.5), (frame, str(to_outline))
        assert to_edge.within(0.6, 1.0, 1.5), (frame, str(to_edge))


@pytest.mark.parametrize("frame", [1, 12])
def test_the_preview_shows_the_plate_the_ink_and_the_textured_ball_where_the_drawing_has_them(rendered, frame):
    """The 8-bit preview on its content: the painted plate comes back as painted away from
    the ball, the ink is dark where the scan's ink is, and inside the outline drawn on that
    frame the ball shows the texture's colours, not the plate."""
    ball, _ = rendered
    shown = read_image(ball.parent / "render" / f"ball.{frame:04d}.png").pixels
    plate = read_image(ball.parent / "plate.png").pixels[..., :3]
    art = read_image(ball.parent / "art" / f"{frame:04d}.png").pixels[..., :3].min(axis=2)
    texture = read_image(ball.parent / "texture.png").pixels[..., :3].reshape(-1, 3)
    assert shown.shape == (320, 480, 4) and np.all(shown[..., 3] == 1.0)
    ball_mask = inside(make_shot.outline(frame, n=4000), shown.shape[:2])
    ink_core, ink_any = art < 0.2, art < 0.9  # the paper is (0.97, 0.96, 0.92), the pen 0.1 at most
    outside = away_from(ball_mask, 4.0) & away_from(ink_any, 3.0)
    within = away_from(~ball_mask, 4.0) & away_from(ink_any, 3.0)
    assert outside.sum() > 100000 and within.sum() > 1000 and ink_core.sum() > 300
    plate_error = np.abs(shown[..., :3][outside] - plate[outside]).max()
    ink_level = shown[..., :3][ink_core].max(axis=1)
    to_texture = cKDTree(texture[::7]).query(shown[..., :3][within])[0]
    to_plate = np.linalg.norm(shown[..., :3][within] - plate[within], axis=1)
    print(f"plate error {plate_error * 255:.2f}/255; ink core p95 {np.percentile(ink_level, 95):.3f}; inside: to the "
          f"texture p95 {np.percentile(to_texture, 95):.4f}, to the plate p5 {np.percentile(to_plate, 5):.3f}")
    assert plate_error < 0.5 / 255  # measured 0: the plate's own 8-bit codes
    assert np.percentile(ink_level, 95) < 0.25  # measured 0.18 / 0.17 (frames 1 / 12)
    assert np.percentile(to_texture, 95) < 0.04  # measured 0.020 / 0.014 (median 0)
    assert np.percentile(to_plate, 5) > 0.15  # measured 0.35 / 0.29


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


def row_entries(ball, frames) -> list:
    """Each frame's contact row, from its cache entry (rows are not delivered: the sheet is)."""
    shot = load_shot(ball)
    cache = Cache(shot.cache_dir)
    keys = make_plan(shot, list(frames), cache).keys
    return [read_image(cache.lookup("contact_row", keys[f]["/Graph/ContactRow"]).files["row"]).pixels for f in frames]


def test_the_contact_sheet_command_stacks_each_frame_s_row_and_the_rows_show_that_frame(ball, capsys):
    """Rendered without sheets (as farm tasks are), ``celtex contact-sheet`` stacks the rows
    of the frames there are, in frame order, pixel for pixel; each row's four panels hold
    that frame: the drawing's ink, the model's uv-image with its red model markers and blue
    drawing markers, the warped ball on grey inside the drawn outline, and the final frame
    (the preview itself)."""
    assert main(["render", str(ball), "--frames", "1-2", "--quiet", "--no-sheets"]) == 0
    sheet_path = ball.parent / "render" / "ball_contact_sheet.png"
    assert not sheet_path.exists()
    capsys.readouterr()
    assert main(["contact-sheet", str(ball)]) == 0
    assert f"contact sheet: {sheet_path}" in capsys.readouterr().out
    rows = row_entries(ball, (1, 2))
    sheet = read_image(sheet_path).pixels
    height, width = rows[0].shape[:2]
    assert (height, width) == (320, 4 * 480 + 3 * 4)  # four panels and their gaps
    assert sheet.shape[:2] == (2 * height, width)
    assert np.array_equal(sheet[:height, ..., :3], rows[0][..., :3]) and np.array_equal(sheet[height:, ..., :3], rows[1][..., :3])
    assert not np.array_equal(rows[0], rows[1])

    for frame, row in zip((1, 2), rows):
        drawing, model, warped, final = (row[:, k * 484:k * 484 + 480, :3] for k in range(4))
        art = read_image(ball.parent / "art" / f"{frame:04d}.png").pixels[..., :3].min(axis=2)
        ball_mask = inside(make_shot.outline(frame, n=4000), art.shape)
        ink = art < 0.9  # the paper is (0.97, 0.96, 0.92), the pen 0.1 at most
        # the drawing: white paper, the ink (or the blue drawing marker over it) dark in red
        assert np.all(drawing[away_from(ink, 3.0)] > 0.95), frame
        assert np.percentile(drawing[art < 0.2][:, 0], 95) < 0.3, frame  # measured 0.09
        # the model: red model markers and blue drawing markers, the blue on the drawing's ink
        red = (model[..., 0] > 0.7) & (model[..., 1] < 0.3) & (model[..., 2] < 0.3)
        blue = (model[..., 2] > 0.7) & (model[..., 0] < 0.3)
        assert red.sum() > 200 and blue.sum() > 200, (frame, red.sum(), blue.sum())  # measured 278-284, 311-315
        assert not np.any(blue & away_from(ink, 3.0)), frame
        # the warped ball on the light grey card, where the drawing has it
        grey = np.all(np.abs(warped - 0.8) < 1.5 / 255, axis=2)
        assert np.all(grey[away_from(ball_mask, 3.0)]), frame
        assert np.mean(grey[away_from(~ball_mask, 3.0)]) < 0.01, frame  # measured 0
        # the final frame: the preview, as rendered
        preview = read_image(ball.parent / "render" / f"ball.{frame:04d}.png").pixels[..., :3]
        assert np.abs(final - preview).max() < 0.5 / 255, frame  # measured 0: the same 8-bit codes
