"""``celtex new``: a shot started from the standard graph layer renders once strokes are added."""

import shutil
from pathlib import Path

from pxr import Usd

from celtex.graph.cli import main

BALL = Path(__file__).resolve().parent.parent / "sample_shots" / "ball"


def test_new_shot_from_the_standard_graph_renders_with_the_artists_markers(tmp_path, capsys):
    for name in ("model.usda", "camera.usda", "texture.png"):
        shutil.copy(BALL / name, tmp_path / name)
    shutil.copytree(BALL / "art", tmp_path / "art")
    args = ["new", str(tmp_path / "shot"), "--model", str(tmp_path / "model.usda"), "--camera",
            str(tmp_path / "camera.usda"), "--art", str(tmp_path / "art/####.png"), "--texture",
            str(tmp_path / "texture.png"), "--frames", "1-12"]
    assert main(args) == 0
    shot = tmp_path / "shot" / "shot.usda"
    stage = Usd.Stage.Open(str(shot))
    assert stage.GetPrimAtPath("/Shot").GetAttribute("resolution").Get() == (480, 320)  # from the first drawing
    assert stage.GetPrimAtPath("/Graph/UvRender").GetRelationship("inputs:model").GetTargets() == ["/Model/Mesh"]
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1, 12)
    del stage  # release the layers, so the render below reads the edited markers layer
    # the artist traces the strokes and pairs them (here: the ball's markers layer)
    shutil.copy(BALL / "markers.usda", tmp_path / "shot" / "markers.usda")
    assert main(["render", str(shot), "--frames", "1", "--quiet"]) == 0
    assert (tmp_path / "shot" / "render" / "frame.0001.png").exists()
    assert (tmp_path / "shot" / "render" / "contact_sheet.png").exists()
    assert main(args) == 2  # never overwrites a shot
    assert "already exists" in capsys.readouterr().err


def test_new_shot_needs_a_mesh_in_the_model_layer(tmp_path, capsys):
    shutil.copy(BALL / "camera.usda", tmp_path / "camera.usda")
    shutil.copy(BALL / "texture.png", tmp_path / "texture.png")
    assert main(["new", str(tmp_path / "shot"), "--model", str(tmp_path / "camera.usda"), "--camera",
                 str(tmp_path / "camera.usda"), "--art", "art/####.png", "--texture", str(tmp_path / "texture.png"),
                 "--frames", "1-3", "--resolution", "64x48"]) == 2
    assert "no Mesh prim found for the model" in capsys.readouterr().err
