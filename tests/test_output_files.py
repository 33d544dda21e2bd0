"""Files celtex writes: USD that USD's own tools accept, and every output saying what made it.

USD's validators (``pxr.UsdValidation``, every validator the installed plug-ins register) must
find nothing in the sample shots' layers, in ``celtex new``'s layers and in every layer a node
writes; USD's dependency walk must resolve every file a shot names, each frame's drawing
included, without "Ill-formed SdfPath" warnings. Every node output (cache entry and
deliverable) carries ``celtex:format`` and the node type and version that made it.
"""

import shutil
from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdUtils, UsdValidation

from sample_shots import SAMPLE_SHOTS, copy_sample_shot

from celtex.graph.cli import main
from celtex.graph.provenance import FORMAT
from celtex.graph.registry import registry
from celtex.graph.shot import load_shot
from celtex.nodes.imageio import read_image

SHOTS = ("ball", "carpet", "fish")


def validation_errors(stage) -> list[str]:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors]


def layer_errors(path) -> list[str]:
    """What USD's validators say about the layer at ``path`` opened as a stage of its own."""
    return [f"{Path(path).name}: {e}" for e in validation_errors(Usd.Stage.Open(str(path)))]


@pytest.mark.parametrize("name", SHOTS)
def test_every_layer_of_a_sample_shot_validates_clean(name, capfd):
    shot = SAMPLE_SHOTS / name / "shot.usda"
    stage = Usd.Stage.Open(str(shot))
    layers = [layer.realPath for layer in stage.GetLayerStack(includeSessionLayers=False)]
    assert len(layers) >= 5  # shot, markers, model, camera, graph
    errors = validation_errors(stage) + [e for path in layers for e in layer_errors(path)]
    assert errors == []
    assert "Ill-formed SdfPath" not in capfd.readouterr().err


def test_a_sample_shots_dependencies_all_resolve_each_frames_drawing_included(capfd):
    layers, assets, unresolved = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(SAMPLE_SHOTS / "ball" / "shot.usda")))
    assert unresolved == []
    names = {Path(a).relative_to(SAMPLE_SHOTS / "ball").as_posix() for a in assets}
    assert {f"art/{f:04d}.png" for f in range(1, 13)} | {"texture.png", "plate.png"} <= names
    assert not any("render" in n or "#" in n for n in names)  # outputs are no dependencies
    err = capfd.readouterr().err
    assert "Ill-formed SdfPath" not in err and "Failed to resolve" not in err


def test_a_sample_shot_packages_with_every_drawing(tmp_path, capfd):
    copy = copy_sample_shot("ball", tmp_path)
    assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(copy)), str(tmp_path / "ball.usdz"))
    import zipfile
    names = set(zipfile.ZipFile(tmp_path / "ball.usdz").namelist())
    assert {f"art/{f:04d}.png" for f in range(1, 13)} <= names
    assert "Failed to resolve" not in capfd.readouterr().err  # anchored ./ paths: nothing remapped twice


def test_celtex_new_writes_layers_that_validate_clean(tmp_path, capfd):
    ball = SAMPLE_SHOTS / "ball"
    for name in ("model.usda", "camera.usda", "texture.png"):
        shutil.copy(ball / name, tmp_path / name)
    shutil.copytree(ball / "art", tmp_path / "art")
    assert main(["new", str(tmp_path / "shot"), "--model", str(tmp_path / "model.usda"), "--camera",
                 str(tmp_path / "camera.usda"), "--art", str(tmp_path / "art/####.png"), "--texture",
                 str(tmp_path / "texture.png"), "--frames", "1-12"]) == 0
    shot = tmp_path / "shot" / "shot.usda"
    assert layer_errors(shot) + layer_errors(tmp_path / "shot" / "markers.usda") == []
    stage = Usd.Stage.Open(str(shot))
    assert validation_errors(stage) == []
    assert "Ill-formed SdfPath" not in capfd.readouterr().err
    art = stage.GetPrimAtPath("/Graph/Scan").GetAttribute("inputs:art")
    assert art.GetTimeSamples() == list(range(1, 13))  # one file per frame, not a pattern
    # (load_shot refuses this shot until pairs are authored, so resolve through USD itself)
    assert Path(art.Get(7).resolvedPath) == (tmp_path / "art" / "0007.png").resolve()


def test_a_shot_with_asset_patterns_still_reads(tmp_path):
    """Shots written before patterns left asset values: frame patterns in assets still resolve."""
    copy = copy_sample_shot("ball", tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(copy))
    art = layer.GetAttributeAtPath("/Graph/Scan.inputs:art")
    for t in list(layer.ListTimeSamplesForPath(art.path)):
        layer.EraseTimeSample(art.path, t)
    art.default = Sdf.AssetPath("art/####.png")
    out = layer.GetPrimAtPath("/Shot/Frame")
    out.RemoveProperty(out.properties["path"])
    Sdf.AttributeSpec(out, "path", Sdf.ValueTypeNames.Asset, Sdf.VariabilityUniform).default = Sdf.AssetPath("render/old.####.exr")
    layer.Save()
    shot = load_shot(copy)
    assert shot.param_value(shot.nodes["/Graph/Scan"], registry().get("scan").param("art"), 3) == str(copy.parent / "art" / "0003.png")
    frame_out = next(o for o in shot.outputs if o.name == "Frame")
    assert shot.output_path(frame_out, 3) == copy.parent / "render" / "old.0003.exr"


@pytest.fixture(scope="module")
def rendered_ball(tmp_path_factory) -> Path:
    """The ball shot's first frame, rendered into a private copy with its own cache."""
    shot = copy_sample_shot("ball", tmp_path_factory.mktemp("rendered"))
    assert main(["render", str(shot), "--frames", "1", "--quiet"]) == 0
    return shot.parent


def test_every_layer_a_node_writes_validates_clean(rendered_ball, capfd):
    layers = sorted((rendered_ball / ".celtex" / "cache").glob("*/*.usda"))
    kinds = {p.parent.name for p in layers}
    assert kinds == {"silhouette", "fit", "ghostbust", "trace", "warp"}  # chains, markers, traces, mesh over
    assert [e for path in layers for e in layer_errors(path)] == []
    assert "Ill-formed SdfPath" not in capfd.readouterr().err


PROVENANCE = ("celtex:format", "celtex:nodeType", "celtex:nodeVersion")


def _metadata(path: Path) -> dict:
    """The provenance entries of a layer's customLayerData or an image's header."""
    found = dict(Sdf.Layer.FindOrOpen(str(path)).customLayerData) if path.suffix == ".usda" else read_image(path).attributes
    return {k: found[k] for k in PROVENANCE if k in found}


def test_every_output_file_says_its_format_and_the_node_that_made_it(rendered_ball):
    cache = rendered_ball / ".celtex" / "cache"
    entries = [p for p in cache.glob("*/*.*") if p.suffix in (".usda", ".exr", ".png")]
    assert len(entries) == 13  # one output each of the 12 tasks of a frame, and the contact sheet once per shot
    for path in entries:
        node_type = registry().get(path.parent.name)
        meta = _metadata(path)
        as_text = path.suffix == ".png"  # PNG text chunks hold strings
        expected = {"celtex:format": FORMAT, "celtex:nodeType": node_type.name, "celtex:nodeVersion": node_type.version}
        assert meta == ({k: str(v) for k, v in expected.items()} if as_text else expected), path
    deliverables = {p.name: _metadata(p) for p in (rendered_ball / "render").rglob("*.0001.*")}
    assert set(deliverables) == {"ball.0001.exr", "ball.0001.png"}
    assert deliverables["ball.0001.exr"]["celtex:nodeType"] == "composite"
    assert deliverables["ball.0001.png"]["celtex:nodeType"] == "preview"
    assert _metadata(rendered_ball / "render" / "ball_contact_sheet.png")["celtex:nodeType"] == "contact_sheet"
