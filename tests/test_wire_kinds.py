"""Semantic wire kinds: an output says what it carries, an input what it takes, and a wire
between kinds that do not match is an invalid shot at load, though both ends are USD."""

import pytest
from sample_shots import copy_sample_shot

from celtex.graph.cli import main
from celtex.graph.declare import Input, Output, WireKind
from celtex.graph.registry import registry

BUILTIN = [t for t in registry().types() if registry().origin(t.name).startswith("celtex.nodes")]


def test_kinds_are_equal_by_name_and_format_and_an_input_may_take_several():
    chains, traces = WireKind("chains", "usd", "one doc"), WireKind("traces", "usd")
    assert chains == WireKind("chains", "usd", "another doc") and chains != WireKind("chains", "exr")
    fit_input = Input("chains", (chains, traces), "chains or traces")
    assert fit_input.takes(traces) and not fit_input.takes(WireKind("markers", "usd"))
    assert fit_input.kinds_text == "chains (usd) or traces (usd)"
    assert Output("markers", WireKind("markers", "usd"), "").extension == ".usda"


def test_a_file_format_is_no_kind():
    with pytest.raises(ValueError, match="kinds must be one WireKind"):
        Input("uv", "exr", "a bare format")
    with pytest.raises(ValueError, match="kind must be a WireKind"):
        Output("uv", "exr", "a bare format")
    with pytest.raises(ValueError, match="unknown file format 'tiff'"):
        WireKind("uv_image", "tiff")
    with pytest.raises(ValueError, match="frame_offset must be an int, got 0.5"):
        Input("mesh", WireKind("mesh_over", "usd"), "half a frame back", frame_offset=0.5)


def test_every_builtin_input_takes_a_kind_some_builtin_node_writes():
    written = {o.kind for t in BUILTIN for o in t.outputs}
    taken = {k for t in BUILTIN for i in t.inputs for k in i.kinds}
    assert taken - written == set()


@pytest.mark.parametrize("input_name, source, message", [
    ("model_markers", "</Graph/Silhouette.outputs:chains>",
     "/Graph/Warp.inputs:model_markers takes markers (usd), but is connected to "
     "/Graph/Silhouette.outputs:chains, which is chains (usd)"),
    ("drawing_markers", "</Graph/Trace.outputs:traces>",
     "/Graph/Warp.inputs:drawing_markers takes markers (usd), but is connected to "
     "/Graph/Trace.outputs:traces, which is traces (usd)"),
])
def test_a_wire_between_mismatched_kinds_is_an_invalid_shot(tmp_path, capsys, input_name, source, message):
    shot = copy_sample_shot("ball", tmp_path)
    text = shot.read_text()
    assert 'over "Graph"\n{\n' in text
    shot.write_text(text.replace('over "Graph"\n{\n', f'over "Graph"\n{{\n    over "Warp"\n    {{\n'
                                 f'        token inputs:{input_name}.connect = {source}\n    }}\n', 1))
    assert main(["render", str(shot), "--quiet"]) == 2
    assert message in capsys.readouterr().err
    assert not (shot.parent / ".celtex").exists()  # refused before anything was computed


def test_fit_takes_chains_and_traces_alike():
    fit = registry().get("fit")
    silhouette, trace = registry().get("silhouette"), registry().get("trace")
    (chains,) = fit.inputs
    assert chains.takes(silhouette.outputs[0].kind) and chains.takes(trace.outputs[0].kind)
