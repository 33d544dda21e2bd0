"""Nodes that run once per shot (the contact sheet's kind): after their per-frame inputs, over
every frame whose inputs are in the cache, keyed by those frames' upstream keys, written like
any terminal output; farm tasks leave them to ``celtex contact-sheet``.

On the toy shot's ``Total`` node (tests/toy_nodes.py: the sum over frames of ``Sum``)."""

import json
import re

import pytest
from toy_nodes import NUMBER
from toy_shot import write_toy_shot

from celtex.graph.cli import main
from celtex.graph.declare import Input, NodeType, Output, Param


def explain_shot(shot, capsys, *args) -> tuple[int, str | None, str]:
    """``celtex render --explain``: exit code, the Total line's status, stdout."""
    capsys.readouterr()
    code = main(["render", str(shot), "--explain", "--quiet", *args])
    out = capsys.readouterr().out
    found = re.search(r"^once/shot +/Graph/Total +(\w+)", out, flags=re.M)
    return code, found and found.group(1), out


def total(shot) -> dict:
    return json.loads((shot.parent / "render" / "toy_total.json").read_text())


def sums(frames) -> float:
    return sum(3 * 2 + 10 * f + f for f in frames)  # Sum's value per frame: scale(3) + source2(10 f) + frame


@pytest.fixture
def shot(tmp_path):
    return write_toy_shot(tmp_path / "shot", frames=4, per_shot=True)


def test_it_runs_after_the_frames_over_every_frame_in_the_cache(shot, capsys):
    assert explain_shot(shot, capsys, "--frames", "1-2")[:2] == (0, "computed")
    assert total(shot) == {"value": sums([1, 2]), "frames": [1, 2]}
    code, status, out = explain_shot(shot, capsys, "--frames", "4")  # frames 1-2 are in the cache already
    assert (code, status) == (0, "computed") and "frames: 2 -> 3" in out
    assert total(shot) == {"value": sums([1, 2, 4]), "frames": [1, 2, 4]}
    assert explain_shot(shot, capsys, "--frames", "1")[1] == "found"  # no frame added, none changed


def test_a_changed_frame_re_keys_it_and_an_unchanged_parameter_elsewhere_does_not(shot, capsys):
    explain_shot(shot, capsys)
    graph = shot.parent / "graph.usda"
    graph.write_text(graph.read_text().replace("3: 30", "3: 31"))  # Source2 on frame 3 only
    code, status, out = explain_shot(shot, capsys, "--frames", "3")
    assert status == "computed" and "upstream of inputs:items changed" in out
    assert total(shot)["value"] == sums([1, 2, 3, 4]) + 1


def test_farm_tasks_leave_it_and_contact_sheet_runs_it_over_what_they_rendered(shot, capsys):
    for frame in ("1", "3"):
        assert main(["frame", str(shot), frame, "--quiet"]) == 0
    assert main(["render", str(shot), "--frames", "2", "--no-sheets", "--quiet"]) == 0
    assert not (shot.parent / "render" / "toy_total.json").exists()
    capsys.readouterr()
    assert main(["contact-sheet", str(shot)]) == 0
    assert "toy_total.json" in capsys.readouterr().out
    assert total(shot) == {"value": sums([1, 2, 3]), "frames": [1, 2, 3]}


def test_a_frame_that_failed_is_left_out_and_the_run_still_fails(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "s", frames=3, fail_frame=2, per_shot=True)
    code, status, _ = explain_shot(shot, capsys)
    assert (code, status) == (1, "computed")
    assert total(shot)["frames"] == [1, 3]


def test_contact_sheet_with_nothing_rendered_says_so(shot, capsys):
    assert main(["contact-sheet", str(shot)]) == 0
    assert "nothing to stack: no frame" in capsys.readouterr().out
    assert not (shot.parent / "render").exists()


@pytest.mark.parametrize("edit, message", [
    (('uniform string path = "render/toy_total.json"', 'uniform string path = "render/toy_total.####.json"'),
     "/Shot/Total.path: render/toy_total.####.json is frame-numbered, but /Graph/Total runs once per shot"),
    (("token inputs:src.connect = </Graph/Source.outputs:data>", "token inputs:src.connect = </Graph/Total.outputs:data>"),
     "/Graph/Scale.inputs:src: /Graph/Total.outputs:data is the output of a node that runs once per shot"),
    (("rel source = </Graph/Total.outputs:data>", "uniform asset sheet = @render/sheet.png@\n        rel source = </Graph/Total.outputs:data>"),
     "/Shot/Total.sheet: contact sheets are a node now"),
])
def test_misuse_is_an_invalid_shot(shot, capsys, edit, message):
    for layer in (shot, shot.parent / "graph.usda"):
        layer.write_text(layer.read_text().replace(*edit))
    assert main(["render", str(shot), "--quiet"]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("declaration, why", [
    ({"frame_varying": True}, "cannot also be frame_varying"),
    ({"inputs": (Input("items", NUMBER, "", multiple=True),)}, "one connection each"),
    ({"params": (Param("offset", "float", 0.0, "animatable"),)}, "animatable=False, and no prim"),
    ({"inputs": (Input("items", NUMBER, "", frame_offset=-1),)}, "runs at no frame: its inputs take no frame_offset"),
])
def test_a_per_shot_declaration_that_cannot_hold_is_refused(declaration, why):
    base = {"name": "bad_total", "per_shot": True, "inputs": (Input("items", NUMBER, ""),),
            "outputs": (Output("data", NUMBER, ""),)}
    bad = type("BadTotal", (NodeType,), {**base, **declaration})
    with pytest.raises(ValueError, match=why):
        bad.check_declaration()
