"""``celtex export`` (nodes/export.py, paper §9.2): the warped model over the frames as one
animated USD that USD's validators accept and that, seen from its camera, is celtex's own
uv-image of the warped model."""

from types import SimpleNamespace

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdValidation
from sample_shots import copy_sample_shot

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import pull
from celtex.graph.shot import load_shot
from celtex.nodes.camera import camera_from_usd
from celtex.nodes.mesh import mesh_from_usd
from celtex.nodes.node_io import shot_camera, shot_mesh
from celtex.nodes.render import stage_with_warp
from celtex.nodes.uv_render import render_uv_image


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export")
    shot = copy_sample_shot("ball", folder)
    out = folder / "ball_warped.usda"
    assert main(["export", str(shot), "--frames", "2-3", "-o", str(out)]) == 0
    return shot, out


def test_the_export_is_a_valid_animated_usd_of_the_warped_mesh_and_the_camera(exported):
    _, out = exported
    stage = Usd.Stage.Open(str(out))
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    assert not errors, [e.GetMessage() for e in errors]
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Warped/Model_Mesh"))
    assert mesh and stage.GetPrimAtPath("/Warped/Camera").GetTypeName() == "Camera"
    assert mesh.GetPointsAttr().GetTimeSamples() == [2.0, 3.0]
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (2.0, 3.0)
    moved = np.array(mesh.GetPointsAttr().Get(3)) - np.array(mesh.GetPointsAttr().Get(2))
    assert np.abs(moved).max() > 0.01  # the ball moves between the frames


def test_seen_from_its_camera_the_export_is_celtex_s_uv_image_of_the_warped_model(exported):
    shot_path, out = exported
    stage = Usd.Stage.Open(str(out))
    shot = load_shot(shot_path)
    cache = Cache(shot.cache_dir)
    width, height = shot.resolution
    for frame in (2, 3):
        (entry,) = pull(shot, frame, cache, ["/Graph/Warp"])[0].values()
        at_frame = SimpleNamespace(stage=lambda: shot.stage, frame=frame, resolution=shot.resolution)
        celtex_uv = render_uv_image(shot_mesh(at_frame, "/Model/Mesh", stage=stage_with_warp(shot.stage, entry.files["mesh"])),
                                    shot_camera(at_frame, "/Camera"))
        exported_uv = render_uv_image(mesh_from_usd(stage.GetPrimAtPath("/Warped/Model_Mesh"), frame),
                                      camera_from_usd(stage.GetPrimAtPath("/Warped/Camera"), frame, width, height))
        assert np.array_equal(exported_uv["id"] > 0, celtex_uv["id"] > 0)
        covered = celtex_uv["id"] > 0
        # measured: 0 (the same float32 points, the same camera)
        for name in ("u", "v", "Z"):
            assert np.abs(exported_uv[name][covered] - celtex_uv[name][covered]).max() < 1e-5, (frame, name)


def test_frames_outside_the_shot_are_refused_and_nothing_is_written(tmp_path, capsys):
    shot = copy_sample_shot("ball", tmp_path)
    out = tmp_path / "warped.usda"
    assert main(["export", str(shot), "--frames", "40-41", "-o", str(out)]) == 2
    assert "40" in capsys.readouterr().err and not out.exists()
