"""Bad usage and invalid shots are refused up front, once, with exit 2 and what to do.

Frame requests are checked as ranges before anything is expanded; worker, batch and step
counts must be positive; marker pairs are checked at load (by the warp's validation hook,
not at the warp once per frame); a missing sublayer is named with the layer that lists it.
"""

import re
from pathlib import Path

import pytest
from sample_shots import copy_sample_shot
from toy_shot import write_toy_shot

from celtex.graph.cli import main


@pytest.fixture
def toy(tmp_path) -> Path:
    return write_toy_shot(tmp_path / "toy", frames=12)


def _refused(capsys, *argv) -> str:
    capsys.readouterr()
    assert main(list(argv)) == 2
    return capsys.readouterr().err


def test_a_billion_frames_is_refused_at_once_naming_the_ranges(toy, capsys):
    err = _refused(capsys, "render", str(toy), "--frames", "1-1000000000", "--quiet")
    assert "frames 13-1000000000 lie outside the shot's range 1-12" in err
    assert not (toy.parent / ".celtex").exists()  # nothing planned, nothing computed
    err = _refused(capsys, "jobspec", str(toy), "--frames", "5-20000000x2")
    assert "frames 13-19999999x2 lie outside the shot's range 1-12" in err


@pytest.mark.parametrize("argv, message", [
    (["--workers", "0"], "argument --workers: must be a whole number of 1 or more, not '0'"),
    (["--workers", "-3"], "argument --workers: must be a whole number of 1 or more, not '-3'"),
    (["--scheduler", "dask", "--batch", "0"], "argument --batch: must be a whole number of 1 or more, not '0'"),
    (["--scheduler", "dask", "--retries", "-1"], "argument --retries: must be a whole number of 0 or more, not '-1'"),
    (["--frames", ""], "empty frame list"),
    (["--frames", "1-4x0"], "the step must be 1 or more, not 0"),
    (["--frames", "1-4x-2"], "the step must be 1 or more, not -2"),
])
def test_non_positive_counts_and_empty_frame_lists_are_usage_errors(toy, capsys, argv, message):
    assert message in _refused(capsys, "render", str(toy), "--quiet", *argv)
    assert not (toy.parent / ".celtex").exists()


def _ball(tmp_path: Path, edit: tuple[str, str] | None = None, *, drop_pairs: bool = False) -> Path:
    shot = copy_sample_shot("ball", tmp_path)
    markers = shot.parent / "markers.usda"
    text = markers.read_text()
    if edit:
        assert edit[0] in text
        text = text.replace(edit[0], edit[1])
    if drop_pairs:  # the markers layer as `celtex new` writes it: an empty pairs scope
        start = text.index('    def "Pairs"')
        text = text[:start] + '    def "Pairs"\n    {\n    }\n}\n'
    markers.write_text(text)
    return shot


@pytest.mark.parametrize("edit, message", [
    (("rel celtex:drawing = </Markers/Strokes/outline>", "rel celtex:drawing = </Markers/Strokes/outlin>"),
     "marker pair /Markers/Pairs/outline.celtex:drawing: the stroke /Markers/Strokes/outlin does not exist"),
    (('celtex:model = "silhouette:0"', 'celtex:model = "silhouete:0"'),
     "marker pair /Markers/Pairs/outline.celtex:model: 'silhouete:0' is no model marker selector; one of "
     "silhouette|border:u0|border:u1|border:v0|border:v1"),
])
def test_a_bad_marker_pair_is_one_message_at_load(tmp_path, capsys, edit, message):
    shot = _ball(tmp_path, edit)
    err = _refused(capsys, "render", str(shot), "--quiet")
    assert err.count(message) == 1, err  # once, not once per frame
    assert not (shot.parent / ".celtex").exists()


def test_a_shot_without_pairs_says_what_to_author(tmp_path, capsys):
    shot = _ball(tmp_path, drop_pairs=True)
    err = _refused(capsys, "render", str(shot), "--quiet")
    assert f"/Graph/Warp.inputs:pairs: no marker pairs under /Markers/Pairs (in {shot.parent / 'markers.usda'})" in err
    assert 'string celtex:model = "silhouette:0"  rel celtex:drawing = </Markers/Strokes/outline>' in err
    assert err.count("no marker pairs") == 1


def test_a_missing_sublayer_is_named_with_the_layer_that_lists_it(toy, capsys):
    toy.write_text(toy.read_text().replace("subLayers = [@./graph.usda@]", "subLayers = [@./graph.usda@, @./camera.usda@]"))
    err = _refused(capsys, "render", str(toy), "--quiet")
    assert f"{toy}: sublayer @./camera.usda@ cannot be opened (not found; {toy.parent / 'camera.usda'})" in err
    (toy.parent / "graph.usda").write_text('#usda 1.0\ndef Scope "Graph" {{ garbage\n')
    err = _refused(capsys, "graph", str(toy))
    assert f"{toy}: sublayer @./graph.usda@ cannot be opened ({toy.parent / 'graph.usda'}:2:" in err
    (toy.parent / "graph.usda").unlink()
    err = _refused(capsys, "graph", str(toy))
    assert "sublayer @./graph.usda@ cannot be opened" in err and "does not exist" not in err


def test_a_node_prim_without_its_type_version_is_refused(toy, capsys):
    graph = toy.parent / "graph.usda"
    graph.write_text(graph.read_text().replace("uniform int node:typeVersion = 1\n", "", 1))
    err = _refused(capsys, "render", str(toy), "--quiet")
    assert "/Graph/Source.node:typeVersion: missing; author the toy_source version the node was written for" in err


def test_a_node_newer_than_this_celtex_is_refused(toy, capsys):
    graph = toy.parent / "graph.usda"
    scale = 'uniform int node:typeVersion = {}\n        uniform token node:type = "toy_scale"'
    assert scale.format(1) in graph.read_text()
    graph.write_text(graph.read_text().replace(scale.format(1), scale.format(7)))
    err = _refused(capsys, "render", str(toy), "--quiet")
    assert "/Graph/Scale.node:typeVersion: the shot needs toy_scale v7, this celtex has v1" in err


def test_progress_counts_skipped_tasks_apart_from_failed_ones(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "s", frames=4)
    (shot.parent / "data" / "in.txt").write_bytes(b"\xff\xfe")  # not text: Source fails; Scale (1 task) and Sum (4) are skipped
    capsys.readouterr()
    assert main(["render", str(shot)]) == 1
    last = capsys.readouterr().err.strip().splitlines()
    progress = [line for line in last if re.search(r"^\d+/\d+ tasks", line)][-1]
    assert "failed 1  skipped 5" in progress, progress
