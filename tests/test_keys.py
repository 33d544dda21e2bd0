"""Cache keys: every declared parameter and input of every registered node type enters the
key (Gaffer's assertHashesValid), and nothing else does."""

import hashlib
from pathlib import Path

import pytest
from pxr import Sdf, Usd

from celtex.graph.keys import hash_ingredients, node_ingredients
from celtex.graph.registry import registry
from celtex.graph.shot import Node, Shot


def _perturbed(p):
    d = p.default
    lo, hi = p.range or (None, None)
    if p.type == "bool":
        return not d
    if p.type in ("int", "float", "double"):
        step = 1 if p.type == "int" else 0.5 * (abs(d) or 1.0)
        new = d + step
        if hi is not None and new > hi:
            new = d - step if lo is None or d - step >= lo else (lo + hi) / 2
        return type(d)(new)
    if p.type == "token" and p.choices:
        return next(c for c in p.choices if c != d)
    if p.type in ("string", "token"):
        return (d or "") + "x"
    if p.type in ("int2", "float2", "float3", "color3f"):
        return (d[0] + 1, *d[1:])
    if p.type.endswith("[]"):
        return list(d) + [list(d)[-1] if d else ("x" if p.type in ("string[]", "token[]") else 1)]
    raise AssertionError(f"no perturbation for {p.type}")


def _key(node_type, tmp_path: Path, perturb: str | None, *, path: str = "/N", frame: float = 1.0) -> str:
    """The key of a ``node_type`` node at prim ``path`` on ``frame``, every parameter at its
    default (or its :func:`_perturbed` value for ``perturb``), nothing animated."""
    stage = Usd.Stage.CreateInMemory()
    for name, value in (("A", 1.0), ("B", 2.0)):
        stage.DefinePrim(f"/{name}", "Xform").CreateAttribute("weight", Sdf.ValueTypeNames.Float).Set(value)
    prim = stage.DefinePrim(path)
    prim.CreateAttribute("node:type", Sdf.ValueTypeNames.Token).Set(node_type.name)
    for n, text in (("a.txt", "one"), ("b.txt", "two")):
        (tmp_path / n).write_text(text)
    for p in node_type.params:
        changed = p.name == perturb
        if p.type == "prim":
            prim.CreateRelationship(f"inputs:{p.name}").SetTargets(["/B" if changed else "/A"])
        elif p.type == "asset":
            prim.CreateAttribute(f"inputs:{p.name}", Sdf.ValueTypeNames.Asset).Set(
                Sdf.AssetPath(str(tmp_path / ("b.txt" if changed else "a.txt"))))
        elif changed:
            prim.CreateAttribute(f"inputs:{p.name}", Sdf.ValueTypeNames.Find(p.type)).Set(_perturbed(p))
    shot = Shot(tmp_path / "shot.usda", stage, [1, 2], (8, 8), tmp_path, {}, [])
    node = Node(path, node_type, prim)
    upstream = {i.name: [("1" if i.name == perturb else "0") * 32 + ":out"] for i in node_type.inputs}
    ingredients, _ = node_ingredients(shot, node, frame, upstream,
                                      lambda path: hashlib.sha256(path.read_bytes()).hexdigest())
    return hash_ingredients(ingredients)


CASES = [(t, name) for t in registry().types() for name in [p.name for p in t.params] + [i.name for i in t.inputs]]


@pytest.mark.parametrize("node_type, name", CASES, ids=[f"{t.name}.{n}" for t, n in CASES])
def test_every_parameter_and_input_changes_the_key(node_type, name, tmp_path):
    assert _key(node_type, tmp_path, name) != _key(node_type, tmp_path, None)


@pytest.mark.parametrize("node_type", registry().types(), ids=lambda t: t.name)
def test_the_key_is_stable_and_ignores_the_prim_path(node_type, tmp_path):
    key = _key(node_type, tmp_path, None)
    assert _key(node_type, tmp_path, None) == key
    assert _key(node_type, tmp_path, None, path="/Graph/Layers/Other") == key  # name and place do not count


@pytest.mark.parametrize("node_type", registry().types(), ids=lambda t: t.name)
def test_the_frame_enters_the_key_only_of_a_frame_varying_type(node_type, tmp_path):
    """Nothing the node reads varies in time here: only a frame-varying type's key changes
    with the frame (DESIGN.md: a frame-invariant node has one key per shot)."""
    same = _key(node_type, tmp_path, None, frame=1.0) == _key(node_type, tmp_path, None, frame=2.0)
    assert same != node_type.frame_varying
