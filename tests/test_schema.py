"""The USD codeless schema: generated from the declarations, committed, and registered."""

import json

import numpy as np

from pxr import Usd

from celtex.graph.schema import builtin_node_types, generate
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
