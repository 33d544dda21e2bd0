"""Upgrades, as OpenTimelineIO does for its schemas.

tests/data/shot_celtex_0_1 is a shot as celtex 0.1 wrote it (``celtex new``'s layers, the
standard graph frozen at that release's node type versions, a warp parameter set by hand).
It is never edited: every later celtex must load it, upgrading what changed. A simulated
version bump (warp v2 renames its parameter ``f`` to ``falloff``, with an upgrade function
registered for v1) shows the upgrade applied in memory with a note, and ``celtex upgrade``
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
from celtex.graph.shot import load_shot
from celtex.graph.upgrade import rename_input
from celtex.nodes.warp import WarpNode

FIXTURE = Path(__file__).resolve().parent / "data" / "shot_celtex_0_1"
GRAPH_NODES = {f"/Graph/{n}" for n in ("Scan", "UvRender", "Silhouette", "FitModel", "Ghostbust", "Trace",
                                       "FitDrawing", "Warp", "Render", "Composite", "ContactRow")}


def test_a_shot_written_by_celtex_0_1_loads_with_this_celtex():
    shot = load_shot(FIXTURE / "shot.usda")
    assert set(shot.nodes) == GRAPH_NODES
    assert [o.name for o in shot.outputs] == ["Frame", "Preview", "ContactSheet"]


class WarpV2(WarpNode):
    """The warp as a later celtex might have it: v2, its ``f`` called ``falloff``."""

    version = 2
    params = tuple(replace(p, name="falloff") if p.name == "f" else p for p in WarpNode.params)


@pytest.fixture
def warp_v2(monkeypatch):
    reg = registry()
    monkeypatch.setitem(reg._types, "warp", WarpV2)
    monkeypatch.setitem(reg._upgrades, ("warp", 1), lambda spec: rename_input(spec, "f", "falloff"))
    return reg


def _layers(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_a_version_bump_upgrades_in_memory_and_celtex_upgrade_writes_it(tmp_path, warp_v2, capsys):
    from pxr import Sdf

    folder = tmp_path / "shot"
    shutil.copytree(FIXTURE, folder)
    shot_layer = folder / "shot.usda"
    before = _layers(folder)
    shot = load_shot(shot_layer)
    warp = shot.nodes["/Graph/Warp"]
    assert warp.type is WarpV2
    assert shot.param_value(warp, WarpV2.param("falloff"), 1) == 3.0  # the shot's own value, under v2's name
    assert [str(n) for n in shot.upgrades] == [
        "/Graph/Warp (warp) v1 -> v2 upgraded in memory; run `celtex upgrade` to write it into shot.usda, graph.usda"]
    del shot, warp
    assert _layers(folder) == before  # loading writes nothing

    capsys.readouterr()
    assert main(["graph", str(shot_layer)]) == 0
    assert "note: /Graph/Warp (warp) v1 -> v2 upgraded in memory" in capsys.readouterr().out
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
        assert spec.properties["node:typeVersion"].default == 2, name
        assert props <= set(spec.properties.keys()) and "inputs:f" not in spec.properties, name

    reloaded = load_shot(shot_layer)
    assert reloaded.upgrades == []
    assert reloaded.param_value(reloaded.nodes["/Graph/Warp"], WarpV2.param("falloff"), 1) == 3.0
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
