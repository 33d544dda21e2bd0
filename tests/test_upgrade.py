"""Upgrades, as OpenTimelineIO does for its schemas.

tests/data/shot_celtex_0_1 is a shot as celtex 0.1 wrote it (``celtex new``'s layers, the
standard graph frozen at that release's node type versions, a warp parameter set by hand).
It is never edited: every later celtex must load it, upgrading what changed (composite v2
split its preview into a node of its own, contact_row v3 left the contact sheet to a
contact_sheet node; nodes/upgrades.py). A simulated
version bump (warp v4 renames its parameter ``f`` to ``falloff``, with an upgrade function
registered for v3) shows the upgrade applied in memory with a note, and ``celtex upgrade``
writing it into the layers that hold the opinions, never the artist's markers layer.
"""

import shutil
from dataclasses import replace
from pathlib import Path

import pytest
from toy_nodes import ToyScale
from toy_shot import write_toy_shot

from celtex.graph.cli import main
from celtex.graph.registry import registry
from celtex.graph.shot import Wire, load_shot
from celtex.graph.upgrade import rename_input
from celtex.nodes.composite import PreviewNode
from celtex.nodes.contact_sheet import ContactSheetNode
from celtex.nodes.warp import WarpNode

FIXTURE = Path(__file__).resolve().parent / "data" / "shot_celtex_0_1"
GRAPH_NODES = {f"/Graph/{n}" for n in ("Scan", "UvRender", "Silhouette", "FitModel", "Ghostbust", "Trace",
                                       "FitDrawing", "Warp", "Render", "Composite", "ContactRow")}
#: Nodes the upgrades add: composite v2's preview node, and the contact_sheet node that took over
#: CeltexOutput.sheet (contact_row v3).
ADDED_NODES = {"/Graph/Preview", "/Graph/ContactSheet"}
#: The upgrades of celtex's own node types the 0.1 shot needs (nodes/upgrades.py).
def _note(node: str, type_name: str, versions: str, layers: str) -> str:
    return f"/Graph/{node} ({type_name}) {versions} upgraded in memory; run `celtex upgrade` to write it into {layers}"


NOTES = [_note("Scan", "scan", "v1 -> v2", "shot.usda, graph.usda"),  # flat-field scans
         _note("Silhouette", "silhouette", "v2 -> v3", "graph.usda"),  # poles on the outline
         _note("FitModel", "fit", "v1 -> v2", "graph.usda"),  # a local kink relaxed, not fatal
         _note("Trace", "trace", "v2 -> v4", "graph.usda"),  # doubled lines, spikes, clipping; one line where two touch
         _note("FitDrawing", "fit", "v1 -> v2", "graph.usda"),
         _note("Warp", "warp", "v1 -> v3", "shot.usda, graph.usda"),  # exact at the markers, off for old shots
         _note("Render", "render", "v1 -> v2", "shot.usda, graph.usda"),  # colour space and wrap from the file
         _note("Composite", "composite", "v1 -> v3", "shot.usda, graph.usda"),  # the preview node split off
         _note("ContactRow", "contact_row", "v2 -> v4", "shot.usda, graph.usda")]  # the contact_sheet node


def test_a_shot_written_by_celtex_0_1_loads_with_this_celtex():
    shot = load_shot(FIXTURE / "shot.usda")
    assert set(shot.nodes) == GRAPH_NODES | ADDED_NODES
    assert [o.name for o in shot.outputs] == ["Frame", "Preview", "ContactSheet"]
    assert [str(n) for n in shot.upgrades] == NOTES
    assert shot.nodes["/Graph/Preview"].type is PreviewNode
    assert shot.nodes["/Graph/Preview"].wires == {"image": [Wire("/Graph/Composite", "frame")]}
    assert shot.nodes["/Graph/ContactSheet"].type is ContactSheetNode
    assert shot.nodes["/Graph/ContactSheet"].wires == {"rows": [Wire("/Graph/ContactRow", "row")]}
    assert [(o.node, o.output, o.path) for o in shot.outputs] == [  # relative to the output root
        ("/Graph/Composite", "frame", "render/frame.####.exr"),  # an asset path, as 0.1 wrote it, still reads
        ("/Graph/Preview", "preview", "render/frame.####.png"),
        ("/Graph/ContactSheet", "sheet", "render/contact_sheet.png")]  # the sheet; the rows stay in the cache
    assert shot.output_path(shot.outputs[0], 3) == FIXTURE / "render" / "frame.0003.exr"


class WarpV4(WarpNode):
    """The warp as a later celtex might have it: v4, its ``f`` called ``falloff``."""

    version = 4
    params = tuple(replace(p, name="falloff") if p.name == "f" else p for p in WarpNode.params)


@pytest.fixture
def warp_v4(monkeypatch):
    reg = registry()
    monkeypatch.setitem(reg._types, "warp", WarpV4)
    monkeypatch.setitem(reg._upgrades, ("warp", 3), lambda spec: rename_input(spec, "f", "falloff"))
    return reg


def _layers(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_a_version_bump_upgrades_in_memory_and_celtex_upgrade_writes_it(tmp_path, warp_v4, capsys):
    from pxr import Sdf

    folder = tmp_path / "shot"
    shutil.copytree(FIXTURE, folder)
    shot_layer = folder / "shot.usda"
    before = _layers(folder)
    shot = load_shot(shot_layer)
    warp = shot.nodes["/Graph/Warp"]
    assert warp.type is WarpV4
    assert shot.param_value(warp, WarpV4.param("falloff"), 1) == 3.0  # the shot's own value, under v4's name
    # in graph order, the warp through both steps: v2's exact = false, then the rename
    assert [str(n) for n in shot.upgrades] == [*NOTES[:5], _note("Warp", "warp", "v1 -> v4", "shot.usda, graph.usda"),
                                               *NOTES[6:]]
    del shot, warp
    assert _layers(folder) == before  # loading writes nothing

    capsys.readouterr()
    assert main(["graph", str(shot_layer)]) == 0
    assert "note: /Graph/Warp (warp) v1 -> v4 upgraded in memory" in capsys.readouterr().out
    assert main(["upgrade", str(shot_layer)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {shot_layer} (the layer as it was: {shot_layer}.bak)" in out
    after = _layers(folder)
    assert set(after) - set(before) == {"shot.usda.bak", "graph.usda.bak"}
    assert after["shot.usda.bak"] == before["shot.usda"] and after["graph.usda.bak"] == before["graph.usda"]
    for untouched in ("markers.usda", "model.usda", "camera.usda"):  # no opinion of a node there
        assert after[untouched] == before[untouched], untouched
    for name, props in (("shot.usda", {"inputs:falloff", "inputs:model"}), ("graph.usda", {"inputs:pairs"})):
        layer = Sdf.Layer.OpenAsAnonymous(str(folder / name))  # as written on disk
        spec = layer.GetPrimAtPath("/Graph/Warp")
        assert spec.properties["node:typeVersion"].default == 4, name
        assert props <= set(spec.properties.keys()) and "inputs:f" not in spec.properties, name

    reloaded = load_shot(shot_layer)
    assert reloaded.upgrades == []
    assert reloaded.param_value(reloaded.nodes["/Graph/Warp"], WarpV4.param("falloff"), 1) == 3.0
    del reloaded
    assert main(["upgrade", str(shot_layer)]) == 0
    assert "is up to date" in capsys.readouterr().out
    assert _layers(folder) == after


def test_a_version_step_without_an_upgrade_function_is_noted_in_the_render_summary(tmp_path, capsys, monkeypatch):
    shot = write_toy_shot(tmp_path / "s", frames=2)
    monkeypatch.setattr(ToyScale, "version", 2)  # a compatible change: no opinion to rewrite
    capsys.readouterr()
    assert main(["render", str(shot), "--quiet"]) == 0
    assert ("  note: /Graph/Scale (toy_scale) v1 -> v2 upgraded in memory; run `celtex upgrade` to write it "
            "into graph.usda") in capsys.readouterr().out


def test_an_upgrade_function_that_fails_is_an_invalid_shot_naming_the_layer(tmp_path, capsys, monkeypatch):
    shot = write_toy_shot(tmp_path / "s", frames=2)
    monkeypatch.setattr(ToyScale, "version", 2)

    def broken(spec):
        raise KeyError("gain")

    monkeypatch.setitem(registry()._upgrades, ("toy_scale", 1), broken)
    capsys.readouterr()
    assert main(["render", str(shot), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{shot.parent / 'graph.usda'}: /Graph/Scale.node:typeVersion: upgrading toy_scale v1 -> v2 failed: KeyError" in err


SAMPLE_SHOTS = Path(__file__).resolve().parent.parent / "sample_shots"


@pytest.mark.parametrize("shot", ["ball", "carpet", "fish"])
def test_the_sample_shots_and_the_standard_graph_are_written_for_this_celtex(shot):
    assert load_shot(SAMPLE_SHOTS / shot / "shot.usda").upgrades == []


def _copy_fixture(tmp_path) -> Path:
    folder = tmp_path / "shot"
    shutil.copytree(FIXTURE, folder)
    return folder / "shot.usda"


def test_celtex_upgrade_writes_the_standard_form_which_loads_without_a_note(tmp_path, capsys):
    from pxr import Sdf

    shot_layer = _copy_fixture(tmp_path)
    assert main(["upgrade", str(shot_layer)]) == 0
    graph = Sdf.Layer.OpenAsAnonymous(str(shot_layer.parent / "graph.usda"))
    preview, sheet = graph.GetPrimAtPath("/Graph/Preview"), graph.GetPrimAtPath("/Graph/ContactSheet")
    assert (preview.specifier, preview.typeName, sheet.typeName) == (Sdf.SpecifierDef, "CeltexPreview", "CeltexContactSheet")
    assert "outputs:preview" not in graph.GetPrimAtPath("/Graph/Composite").properties
    shot_spec = Sdf.Layer.OpenAsAnonymous(str(shot_layer))
    output = shot_spec.GetPrimAtPath("/Shot/ContactSheet")
    assert "sheet" not in output.properties
    assert output.properties["path"].typeName == Sdf.ValueTypeNames.String
    assert output.properties["path"].default == "render/contact_sheet.png"
    reloaded = load_shot(shot_layer)
    assert reloaded.upgrades == []
    assert set(reloaded.nodes) == GRAPH_NODES | ADDED_NODES


def test_display_and_view_authored_on_a_v1_composite_move_to_its_preview_node(tmp_path):
    shot_layer = _copy_fixture(tmp_path)
    _author(shot_layer, {"/Graph/Composite": {"inputs:view": ("String", "Un-tone-mapped")}})  # the copy's shot layer
    shot = load_shot(shot_layer)
    preview = shot.nodes["/Graph/Preview"]
    assert shot.param_value(preview, PreviewNode.param("view"), 1) == "Un-tone-mapped"
    assert not shot.nodes["/Graph/Composite"].prim.GetAttribute("inputs:view")
    assert [str(n) for n in shot.upgrades] == NOTES


def _author(layer_path: Path, opinions: dict) -> None:
    """Author ``{prim: {attribute: (value type, value or {time: value})}}`` as overs in a layer."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(layer_path))
    for prim_path, attributes in opinions.items():
        prim = Sdf.CreatePrimInLayer(layer, prim_path)
        for name, (value_type, value) in attributes.items():
            attr = Sdf.AttributeSpec(prim, name, getattr(Sdf.ValueTypeNames, value_type))
            if isinstance(value, dict):
                for time, sample in value.items():
                    layer.SetTimeSample(attr.path, time, sample)
            else:
                attr.default = value
    layer.Save()


def _write_png(path: Path, pixels) -> None:
    import OpenImageIO as oiio

    path.parent.mkdir(parents=True, exist_ok=True)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], "uint8"))
    out.write_image(pixels)
    out.close()


def test_the_upgraded_0_1_shot_renders_its_preview_frames_and_contact_sheet(tmp_path, capsys):
    """The fixture names art and a texture it does not hold, and pairs its outline with a
    silhouette its flat quad does not have (its edges are the surface's borders): the copy gets
    a square drawn around the quad and a pair of its left edge with the model's u = 0 border."""
    import numpy as np

    shot_layer = _copy_fixture(tmp_path)
    folder = shot_layer.parent
    drawing = np.full((48, 64, 3), 255, np.uint8)
    drawing[12:14, 20:45] = drawing[35:37, 20:45] = drawing[12:37, 20:22] = drawing[12:37, 43:45] = 0
    for frame in (1, 2):
        _write_png(folder / "art" / f"{frame:04d}.png", drawing)
    texture = np.zeros((32, 32, 3), np.uint8)
    texture[::2, ::2] = 255
    _write_png(folder / "texture.png", texture)
    _author(shot_layer, {"/Markers/Strokes/outline": {"wrap": ("Token", "nonperiodic"), "curveVertexCounts": ("IntArray", [2]),
                                                      "points": ("Point3fArray", {1: [(21, 13, 0), (21, 36, 0)]})},
                         "/Markers/Pairs/outline": {"celtex:model": ("String", "border:u0")}})
    capsys.readouterr()
    assert main(["render", str(shot_layer), "--quiet"]) == 0
    out = capsys.readouterr().out
    for note in NOTES:
        assert f"note: {note}" in out
    render = folder / "render"
    assert sorted(p.name for p in render.iterdir()) == [
        "contact_sheet.png", "frame.0001.exr", "frame.0001.png", "frame.0002.exr", "frame.0002.png"]
    from celtex.nodes.imageio import read_image

    preview = read_image(render / "frame.0001.png").pixels
    sheet = read_image(render / "contact_sheet.png").pixels
    assert preview.shape[:2] == (48, 64)
    assert sheet.shape[:2] == (2 * 48, 4 * 64 + 3 * 4)  # two rows of four full-size panels, 4-pixel gaps


@pytest.mark.parametrize("authored, levels, flat_field", [("", "auto", True),
                                                          ("float inputs:white_point = 0.8", "manual", False)])
def test_a_v1_scan_keeps_levels_it_chose_by_hand_and_takes_the_measured_ones_otherwise(tmp_path, authored, levels, flat_field):
    folder = tmp_path / "shot"
    shutil.copytree(FIXTURE, folder)
    graph = folder / "graph.usda"
    graph.write_text(graph.read_text().replace('''        uniform int node:typeVersion = 1
        token outputs:ink''', f'''        uniform int node:typeVersion = 1
        {authored}
        token outputs:ink''', 1))
    shot = load_shot(folder / "shot.usda")
    scan = shot.nodes["/Graph/Scan"]
    assert shot.param_value(scan, scan.type.param("levels"), 1) == levels
    assert shot.param_value(scan, scan.type.param("flat_field"), 1) is flat_field
