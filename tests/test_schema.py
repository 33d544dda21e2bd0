"""The USD codeless schema: generated from the declarations, committed, and registered."""

import json
import os
import shutil
from pathlib import Path

import numpy as np

from pxr import Usd

from celtex.graph.cli import main
from celtex.graph.schema import builtin_node_types, generate, update_contracts
from celtex.schemas import SCHEMA_DIR


def test_committed_schema_matches_the_declarations():
    usda, plug = generate(builtin_node_types())
    assert (SCHEMA_DIR / "generatedSchema.usda").read_text() == usda, "run `celtex schema`"
    assert (SCHEMA_DIR / "plugInfo.json").read_text() == plug, "run `celtex schema`"


def test_prim_definitions_are_found_in_the_schema_registry():
    registry = Usd.SchemaRegistry()
    names = ["CeltexShot", "CeltexOutput"] + [t.schema_name() for t in builtin_node_types()]
    types = json.loads((SCHEMA_DIR / "plugInfo.json").read_text())["Plugins"][0]["Info"]["Types"]
    assert sorted(v["alias"]["UsdSchemaBase"] for v in types.values()) == sorted(names)
    for name in names:
        definition = registry.FindConcretePrimDefinition(name)
        assert definition is not None, f"{name} is not registered"
    shot = registry.FindConcretePrimDefinition("CeltexShot")
    assert "resolution" in shot.GetPropertyNames()
    stage = Usd.Stage.CreateInMemory()
    assert tuple(stage.DefinePrim("/Shot", "CeltexShot").GetAttribute("resolution").Get()) == (512, 512)


def test_every_node_of_the_standard_graph_is_a_prim_of_its_type_s_schema():
    from celtex.graph.registry import registry
    from celtex.nodes import register

    layers = Path(register.__code__.co_filename).parent / "layers"
    stage = Usd.Stage.Open(str(layers / "celtex" / "standard_graph.usda"))
    nodes = [p for p in stage.Traverse() if p.HasAttribute("node:type")]
    assert len(nodes) >= 14  # measured 15
    for prim in nodes:
        node_type = registry().get(prim.GetAttribute("node:type").Get())
        assert prim.GetTypeName() == node_type.schema_name(), (str(prim.GetPath()), prim.GetTypeName())


def test_every_builtin_parameter_default_is_in_the_schema():
    registry = Usd.SchemaRegistry()
    stage = Usd.Stage.CreateInMemory()
    for t in builtin_node_types():
        prim = stage.DefinePrim(f"/{t.schema_name()}", t.schema_name())
        assert prim.GetAttribute("node:type").Get() == t.name
        assert registry.FindConcretePrimDefinition(t.schema_name()) is not None
        for p in t.params:
            if p.type in ("prim", "asset") or p.default is None:
                continue
            value = prim.GetAttribute(f"inputs:{p.name}").Get()
            expected = p.default
            if isinstance(expected, float) or (isinstance(expected, (list, tuple)) and isinstance(expected[0], float)):
                assert np.allclose(list(value) if isinstance(expected, (list, tuple)) else value, expected,
                                   rtol=1e-6, atol=0), (t.name, p.name)  # float32 in USD
            elif isinstance(expected, (list, tuple)):
                assert list(value) == list(expected), (t.name, p.name)
            else:
                assert value == expected, (t.name, p.name)


def test_importing_celtex_registers_nothing_with_usd_until_a_shot_is_loaded(tmp_path):
    # a fresh interpreter, as inside a host application: importing celtex (engine, CLI,
    # nodes) leaves the host's USD alone; loading a shot registers the schema, before any
    # stage is opened, so its prim definitions are found
    import subprocess
    import sys

    from toy_shot import write_toy_shot

    shot = write_toy_shot(tmp_path / "s", frames=1)
    script = f"""
import celtex.graph, celtex.graph.cli, celtex.graph.shot, celtex.graph.execute, celtex.nodes
from celtex.graph.registry import registry
registry()
from pxr import Plug, Usd
print("before", [p.name for p in Plug.Registry().GetAllPlugins() if p.name == "celtex"])
from celtex.graph.shot import load_shot
load_shot({str(shot)!r})
print("after", [p.name for p in Plug.Registry().GetAllPlugins() if p.name == "celtex"],
      Usd.SchemaRegistry().FindConcretePrimDefinition("CeltexShot") is not None)
"""
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["before []", "after ['celtex'] True"]


def test_committed_file_contracts_match_the_declarations():
    files = {p.name: p.read_text() for p in sorted((SCHEMA_DIR / "files").glob("*.md"))}
    assert update_contracts(files, builtin_node_types()) == files, "run `celtex schema`"


def test_every_parameter_of_every_node_is_in_its_file_contract():
    text = "\n".join(p.read_text() for p in (SCHEMA_DIR / "files").glob("*.md"))
    for t in builtin_node_types():
        for name in [p.name for p in t.params] + [i.name for i in t.inputs]:
            assert f"| `inputs:{name}` |" in text, (t.name, name)
        for o in t.outputs:
            assert f"| `outputs:{o.name}` |" in text, (t.name, o.name)


def _schema_copy(tmp_path):
    copy = tmp_path / "schemas"
    shutil.copytree(SCHEMA_DIR, copy, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    return copy


def test_schema_check_fails_when_a_contract_table_drifts_and_schema_rewrites_only_the_table(tmp_path, capsys):
    copy = _schema_copy(tmp_path)
    warp = copy / "files" / "warp.md"
    text = warp.read_text()
    drifted = text.replace("| `inputs:f` | `float` | `2.5` |", "| `inputs:f` | `float` | `3.0` |", 1)
    drifted = drifted.replace("## Parameters\n", "## Parameters\n\nA hand-written line stays.\n", 1)
    assert drifted.count("hand-written") == 1 and "`3.0`" in drifted
    warp.write_text(drifted)
    assert main(["schema", "--check", "--out", str(copy)]) == 1
    assert "warp.md" in capsys.readouterr().err
    assert main(["schema", "--out", str(copy)]) == 0
    fixed = warp.read_text()
    assert fixed == text.replace("## Parameters\n", "## Parameters\n\nA hand-written line stays.\n", 1)
    assert main(["schema", "--check", "--out", str(copy)]) == 0


def test_a_node_without_a_generated_part_in_any_contract_is_refused(tmp_path, capsys):
    copy = _schema_copy(tmp_path)
    warp = copy / "files" / "warp.md"
    text = warp.read_text()
    start, end = text.index("<!-- celtex schema: warp"), text.index("<!-- celtex schema: end warp -->")
    warp.write_text(text[:start] + text[end + len("<!-- celtex schema: end warp -->"):])
    assert main(["schema", "--check", "--out", str(copy)]) == 2
    assert "no file contract has a generated part for warp" in capsys.readouterr().err


def test_schema_check_fails_on_a_drifted_or_missing_schema_and_rewrites_nothing(tmp_path, capsys):
    from celtex.graph.cli import main

    assert main(["schema", "--out", str(tmp_path)]) == 0
    usda, plug = tmp_path / "generatedSchema.usda", tmp_path / "plugInfo.json"
    assert usda.read_text() == (SCHEMA_DIR / "generatedSchema.usda").read_text()
    assert main(["schema", "--check", "--out", str(tmp_path)]) == 0
    assert "schema up to date" in capsys.readouterr().out
    drifted = usda.read_text().replace("uniform int2 resolution = (512, 512)", "uniform int2 resolution = (640, 480)")
    assert drifted != usda.read_text()
    usda.write_text(drifted)
    assert main(["schema", "--check", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert f"schema out of date: {usda}; run `celtex schema`" in err and str(plug) not in err
    assert usda.read_text() == drifted  # --check only checks
    plug.unlink()
    assert main(["schema", "--check", "--out", str(tmp_path)]) == 1
    assert str(plug) in capsys.readouterr().err
