"""Bad input through the real CLI on a copy of the ball shot: each case fails its node at the
frame with exit code 1 and a message naming the node, the frame and the file or selector at
fault, and leaves every committed cache entry whole (paper-independent: the engine contract
of README.md, "Exit codes", and DESIGN.md's write-once cache).

Frame 2 is the one broken; frame 1 renders beside it, so each run also proves that the other
frames finish and that the shared upstream entries stay valid.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt
from sample_shots import copy_sample_shot
from test_engine import verify_cache

from celtex.graph.cli import main
from celtex.nodes.imageio import read_image, write_png8

FRAME = 2


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory) -> Path:
    """The ball's frames 1-2 rendered once, so that each case recomputes only what it breaks."""
    shot = copy_sample_shot("ball", tmp_path_factory.mktemp("warm"))
    assert main(["render", str(shot), "--frames", f"1-{FRAME}", "--quiet"]) == 0
    return shot.parent / ".celtex"


@pytest.fixture
def ball(tmp_path, warm_cache) -> Path:
    """A copy of the ball shot with a copy of the warm cache beside it."""
    shot = copy_sample_shot("ball", tmp_path)
    shutil.copytree(warm_cache, shot.parent / ".celtex")
    return shot


def _edit(layer_path: Path, edit) -> None:
    stage = Usd.Stage.Open(str(layer_path))
    edit(stage)
    stage.GetRootLayer().Save()


def _stroke_points(shot: Path, change) -> None:
    """Replace the outline stroke's points at FRAME by ``change(points (N, 2))``."""
    def edit(stage):
        curves = UsdGeom.BasisCurves.Get(stage, "/Markers/Strokes/outline")
        xy = np.asarray(curves.GetPointsAttr().Get(FRAME), dtype=np.float64)[:, :2]
        xy = change(xy)
        curves.GetPointsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(float(x), float(y), 0.0) for x, y in xy]), FRAME)
        curves.GetCurveVertexCountsAttr().Set(Vt.IntArray([len(xy)] if len(xy) else []), FRAME)
    _edit(shot.parent / "markers.usda", edit)


def _pair_attr(shot: Path, name: str, value) -> None:
    """Set the outline pair's attribute ``name`` to ``value`` at FRAME only."""
    def edit(stage):
        attr = stage.GetPrimAtPath("/Markers/Pairs/outline").GetAttribute(name)
        attr.Set(attr.Get(), FRAME - 1)
        attr.Set(value, FRAME)
    _edit(shot.parent / "markers.usda", edit)


def _shot_param(shot: Path, node: str, name: str, value: str) -> None:
    def edit(stage):
        prim = stage.OverridePrim(f"/Graph/{node}")
        prim.CreateAttribute(f"inputs:{name}", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(value))
    _edit(shot, edit)


def model_marker_missing(shot):
    _pair_attr(shot, "celtex:model", "silhouette:5")
    return "Warp", ["/Markers/Pairs/outline", "no model marker 'silhouette:5'"]


def drawing_stroke_missing(shot):
    _stroke_points(shot, lambda xy: xy[:0])
    return "Warp", ["/Markers/Pairs/outline", "/Markers/Strokes/outline", "no points"]


def stroke_with_one_point(shot):
    _stroke_points(shot, lambda xy: xy[:1])
    return "Trace", ["/Markers/Strokes/outline", "1 distinct point"]


def nan_in_stroke(shot):
    _stroke_points(shot, lambda xy: np.where(np.arange(len(xy))[:, None] == 3, np.nan, xy))
    return "Trace", ["/Markers/Strokes/outline", "NaN"]


def weight_not_positive(shot):
    _pair_attr(shot, "celtex:weight", 0.0)
    return "Warp", ["/Markers/Pairs/outline", "celtex:weight must be a positive number"]


def texture_missing(shot):
    (shot.parent / "texture.png").unlink()
    return "Render", ["texture.png"]


def texture_with_two_channels(shot):
    write_png8(shot.parent / "texture.png", np.full((16, 16, 2), 0.5, np.float32))
    return "Render", ["texture.png", "this one 2"]


def matte_of_another_size(shot):
    texture = read_image(shot.parent / "texture.png")
    write_png8(shot.parent / "matte.png", np.ones((texture.height // 2, texture.width, 1), np.float32))
    _shot_param(shot, "Render", "matte", "matte.png")
    return "Render", ["matte.png", f"{texture.width}x{texture.height // 2}"]


def plate_missing(shot):
    (shot.parent / "plate.png").unlink()
    return "Composite", ["plate.png"]


def mesh_without_st(shot):
    _edit(shot.parent / "model.usda", lambda stage: stage.GetPrimAtPath("/Model/Mesh").RemoveProperty("primvars:st"))
    return "UvRender", ["model.usda", "st"]


CASES = [model_marker_missing, drawing_stroke_missing, stroke_with_one_point, nan_in_stroke, weight_not_positive,
         texture_missing, texture_with_two_channels, matte_of_another_size, plate_missing, mesh_without_st]


@pytest.mark.parametrize("case", CASES, ids=[c.__name__ for c in CASES])
def test_bad_input_fails_its_node_naming_frame_and_file_and_leaves_the_cache_whole(case, ball, capsys):
    node, mentions = case(ball)
    _fails(ball, capsys, node, mentions)


def test_every_damaged_exr_scan_fails_the_scan_naming_frame_and_file(ball, capsys, testdata):
    damaged = sorted((testdata / "exr" / "damaged").glob("*.exr"))
    assert damaged

    def edit(stage):  # frame 2's drawing is an EXR scan
        art = stage.OverridePrim("/Graph/Scan").CreateAttribute("inputs:art", Sdf.ValueTypeNames.Asset)
        art.Set(Sdf.AssetPath("art/####.png"), FRAME - 1)
        art.Set(Sdf.AssetPath("art/####.exr"), FRAME)
    _edit(ball, edit)
    for path in damaged:
        shutil.copy(path, ball.parent / "art" / f"{FRAME:04d}.exr")
        _fails(ball, capsys, "Scan", [f"art/{FRAME:04d}.exr"])


def _fails(ball: Path, capsys, node: str, mentions: list[str]) -> None:
    """Render frames 1-2: exit code 1, ``node`` failed at FRAME with ``mentions`` in its
    message, and the cache holds only whole entries."""
    capsys.readouterr()
    code = main(["render", str(ball), "--frames", f"1-{FRAME}", "--quiet"])
    err = capsys.readouterr().err
    print(err)
    assert code == 1, err
    lines = [line for line in err.splitlines() if f"node /Graph/{node} (" in line and f"failed at frame {FRAME}" in line]
    assert lines, f"no failure of /Graph/{node} at frame {FRAME} in:\n{err}"
    line = lines[0]
    for text in mentions:
        assert text in line, f"{text!r} not in {line!r}"
    assert verify_cache(ball.parent / ".celtex" / "cache") > 0
