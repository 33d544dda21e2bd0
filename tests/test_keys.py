"""Cache keys and what compute sees, for every registered node type (Gaffer's
assertHashesValid, tests/hashes_valid.py): each declared parameter, input and read prim
changes the key; nothing undeclared does, and compute does not see it. A node type that reads
a prim it never declared is refused by the same check."""

import hashlib
import shutil
from pathlib import Path

import pytest
from pxr import Sdf, Usd
from hashes_valid import check_hashes_valid
from sample_shots import add_output, copy_sample_shot
from toy_nodes import ToyPeek, ToyPeekAround
from test_fallible import write as write_fallible_shot
from test_messages import SHOT as WARNING_SHOT
from test_acquire import add_acquire
from test_shade import add_shading, shade_the_composite
from toy_shot import write_toy_shot

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import make_plan, make_shot_plan
from celtex.graph.keys import hash_ingredients, node_ingredients, prim_digest
from celtex.graph.registry import registry
from celtex.graph.shot import Node, Shot, load_shot


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    """The ball (every celtex node type: it delivers its ST-map, AOVs, motion vectors and
    shading here too, composites lit by the shading, and acquires a texture from its first drawing) and the toy shots
    (every toy type), frames 1-2 rendered: their tasks for frame 1 (frame 2 for a type reading
    its neighbour frames, which frame 1 has no frame before for), and their per-shot tasks,
    by node type."""
    folder = tmp_path_factory.mktemp("shots")
    ball = copy_sample_shot("ball", folder)
    add_output(ball, "StMap", "/Graph/StMap.outputs:stmap", "render/ball_stmap.####.exr")
    add_output(ball, "Aovs", "/Graph/Aovs.outputs:aovs", "render/ball_aovs.####.exr")
    add_output(ball, "MotionVectors", "/Graph/MotionVectors.outputs:vectors", "render/ball_vectors.####.exr")
    add_shading(ball)
    shade_the_composite(ball, "diffuse+specular")  # the composite lit by them
    add_acquire(ball, "./art/0001.png")
    add_output(ball, "Acquired", "/Graph/Acquire.outputs:texture", "render/acquired.####.exr")
    (folder / "warning").mkdir()
    (folder / "warning" / "shot.usda").write_text(WARNING_SHOT)
    tasks = {}
    for path in (ball, write_toy_shot(folder / "toy", frames=3, per_shot=True, neighbours=True),
                 folder / "warning" / "shot.usda", write_fallible_shot(folder / "fallible", fail_frame=-1)):
        assert main(["render", str(path), "--frames", "1-2", "--quiet"]) == 0
        shot = load_shot(path)
        cache = Cache(shot.cache_dir)
        planned = [*make_plan(shot, [1], cache).tasks.values(), *make_plan(shot, [2], cache).tasks.values(),
                   *make_shot_plan(shot, cache, {}).tasks.values()]
        for task in planned:  # the first with every wired input read (none outside the shot)
            if task.node_type not in tasks or not all(tasks[task.node_type][2].inputs.values()):
                tasks[task.node_type] = (shot, cache, task)
    yield tasks
    shutil.rmtree(folder)


@pytest.mark.parametrize("node_type", registry().names())
def test_every_node_type_keys_what_it_reads_and_reads_only_what_it_declares(node_type, shots, tmp_path):
    assert node_type in shots, f"no node of type {node_type} in the test shots: add one to check it"
    check_hashes_valid(*shots[node_type], tmp_path)


@pytest.mark.parametrize("bad, failure", [
    (ToyPeek, "toy_peek: compute failed on the stage masked to its declared prims []"),
    (ToyPeekAround, "toy_peek_around: compute failed when the prims it does not declare are blocked"),
], ids=["through-its-stage", "around-its-stage"])
def test_the_check_refuses_a_node_that_reads_a_prim_it_never_declared(bad, failure, shots, tmp_path):
    shot, cache, _ = shots["toy_source"]
    layer = Sdf.Layer.CreateAnonymous("peek.usda")  # the bad node's prim, in a layer of its own
    authoring = Usd.Stage.Open(layer)
    authoring.DefinePrim("/Peek").CreateAttribute("node:type", Sdf.ValueTypeNames.Token).Set(bad.name)
    root = shot.stage.GetRootLayer()
    root.subLayerPaths.append(layer.identifier)
    try:
        shot.nodes["/Peek"] = Node("/Peek", bad, shot.stage.GetPrimAtPath("/Peek"))
        (task,) = make_plan(shot, [1], cache, ["/Peek"]).tasks.values()
        with pytest.raises(AssertionError) as raised:
            check_hashes_valid(shot, cache, task, tmp_path)
        assert str(raised.value).startswith(failure)
    finally:
        del shot.nodes["/Peek"]
        root.subLayerPaths.remove(layer.identifier)


# --- a node alone: each parameter and input in the key, the prim path and (unless frame-varying) the frame not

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


def _key(node_type, tmp_path: Path, perturb: str | None, *, path: str = "/N", frame: float = 1.0,
         texts: tuple[str, str] = ("one", "two")) -> str:
    """The key of a ``node_type`` node at prim ``path`` on ``frame`` of a shot of frames 1-4, every parameter at its
    default (or its :func:`_perturbed` value for ``perturb``), nothing animated; its asset
    parameters name ``tmp_path``/a.txt (b.txt perturbed), which hold ``texts``."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateInMemory()
    for name, value in (("A", 1.0), ("B", 2.0)):
        stage.DefinePrim(f"/{name}", "Xform").CreateAttribute("weight", Sdf.ValueTypeNames.Float).Set(value)
    prim = stage.DefinePrim(path)
    prim.CreateAttribute("node:type", Sdf.ValueTypeNames.Token).Set(node_type.name)
    for n, text in zip(("a.txt", "b.txt"), texts):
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
    shot = Shot(tmp_path / "shot.usda", stage, [1, 2, 3, 4], (8, 8), tmp_path, {}, [])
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
    with the frame (DESIGN.md: a frame-invariant node has one key per shot). Frames 2 and 3
    of 1-4, since a node reading its neighbours (motion vectors) tells the shot's first and
    last frames from the others, which have them."""
    same = _key(node_type, tmp_path, None, frame=2.0) == _key(node_type, tmp_path, None, frame=3.0)
    assert same != node_type.frame_varying


def test_a_node_reading_its_neighbour_frames_keys_its_prims_there_too(tmp_path):
    """Motion vectors read the camera and the model at N-1 and N+1 too: a change of the camera
    on frame 1 or 3 only re-keys them on frame 2, and not the AOVs, which read frame 2 alone;
    the shot's first frame, which has no frame before, keys that too."""
    def keys(frame):
        out = {}
        for node_type in (registry().get("motion_vectors"), registry().get("aovs")):
            prim = stage.GetPrimAtPath("/N") or stage.DefinePrim("/N")
            for p in node_type.params:
                if p.type == "prim":
                    prim.CreateRelationship(f"inputs:{p.name}").SetTargets(["/Camera"])
            upstream = {i.name: ["0" * 32 + ":out"] for i in node_type.inputs}
            node = Node("/N", node_type, prim)
            out[node_type.name] = hash_ingredients(node_ingredients(shot, node, frame, upstream, None)[0])
        return out

    stage = Usd.Stage.CreateInMemory()
    focal = stage.DefinePrim("/Camera", "Camera").CreateAttribute("focalLength", Sdf.ValueTypeNames.Float)
    for frame in (1, 2, 3):
        focal.Set(35.0, frame)
    shot = Shot(tmp_path / "shot.usda", stage, [1, 2, 3], (8, 8), tmp_path, {}, [])
    before = keys(2)
    for neighbour in (1, 3):
        focal.Set(50.0, neighbour)
        after = keys(2)
        assert after["motion_vectors"] != before["motion_vectors"] and after["aovs"] == before["aovs"], neighbour
        focal.Set(35.0, neighbour)
    assert keys(2) == before
    assert keys(1)["motion_vectors"] != before["motion_vectors"] and keys(1)["aovs"] == before["aovs"]


ASSET_TYPES = [t for t in registry().types() if any(p.type == "asset" for p in t.params)]


@pytest.mark.parametrize("node_type", ASSET_TYPES, ids=lambda t: t.name)
def test_an_asset_parameter_keys_its_file_s_content_not_its_path(node_type, tmp_path):
    """The key holds an external file's digest: the same bytes in another folder (a shot
    moved to another disk) keep it; other bytes at the same path change it."""
    key = _key(node_type, tmp_path / "here", None)
    assert _key(node_type, tmp_path / "there", None) == key
    assert _key(node_type, tmp_path / "edited", None, texts=("one!", "two")) != key


def test_what_a_node_reads_from_outside_the_shot_enters_its_key_and_only_its_own(tmp_path):
    """An Environment's identity (the OCIO config, for the colour nodes) is in the key of the
    types that declare it: another identity re-keys them, and a type without one ignores it."""
    from celtex.graph.declare import Environment

    base = registry().get("fit")
    assert not base.environment
    identity = {"value": "config one"}
    reading = type("FitReadingInk", (base,), {"environment": (Environment("ink", lambda: identity["value"], "test"),)})
    before, plain = _key(reading, tmp_path, None), _key(base, tmp_path, None)
    identity["value"] = "config two"
    assert _key(reading, tmp_path, None) != before
    assert _key(base, tmp_path, None) == plain != before


def test_a_per_shot_node_s_key_holds_the_frames_it_takes(tmp_path):
    """A per-shot node's key is over its frames (DESIGN.md): one more frame re-keys it; a
    per-frame node's ingredients have no frame list at all."""
    per_shot = registry().get("contact_sheet")
    stage = Usd.Stage.CreateInMemory()
    prim = stage.DefinePrim("/Sheet")
    shot = Shot(tmp_path / "shot.usda", stage, [1, 2, 3], (8, 8), tmp_path, {}, [])
    node = Node("/Sheet", per_shot, prim)
    upstream = {i.name: [] for i in per_shot.inputs}
    keys = [hash_ingredients(node_ingredients(shot, node, None, upstream, None, frames=frames)[0])
            for frames in ([1, 2], [1, 2, 3])]
    assert keys[0] != keys[1]
    ingredients, _ = node_ingredients(shot, Node("/Fit", registry().get("fit"), prim), 1.0,
                                      {i.name: [] for i in registry().get("fit").inputs}, None)
    assert "frames" not in ingredients


# --- what a prim's digest holds (a node reading a prim: the model, the camera, the markers) --

def _digest_stage(path: Path):
    """A mesh under a moved group: an unset attribute sorting before a set one, an asset
    path, a quaternion, points, and a relationship."""
    from pxr import Gf, UsdGeom, Vt

    stage = Usd.Stage.CreateNew(str(path))
    group = UsdGeom.Xform.Define(stage, "/Group")
    group.AddTranslateOp().Set(Gf.Vec3d(1.0, 2.0, 3.0))
    mesh = UsdGeom.Mesh.Define(stage, "/Group/Model")
    mesh.GetPrim().CreateAttribute("a:unset", Sdf.ValueTypeNames.Float)  # declared, no value
    mesh.GetPrim().CreateAttribute("b:gain", Sdf.ValueTypeNames.Float).Set(1.0)
    mesh.GetPrim().CreateAttribute("c:texture", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath("wood.png"))
    mesh.GetPrim().CreateAttribute("d:orient", Sdf.ValueTypeNames.Quatf).Set(Gf.Quatf(1.0, 0.0, 0.0, 0.0))
    mesh.CreatePointsAttr(Vt.Vec3fArray([(0, 0, 0), (1, 0, 0), (0, 1, 0)]))
    mesh.GetPrim().CreateRelationship("e:pair").SetTargets(["/Group"])
    stage.GetRootLayer().Save()
    return stage


def test_a_prim_digest_changes_with_its_world_transform_every_attribute_and_its_relationships(tmp_path):
    from pxr import Gf

    stage = _digest_stage(tmp_path / "prim.usda")
    model = stage.GetPrimAtPath("/Group/Model")
    before = prim_digest(model, 1.0)
    edits = [
        lambda: stage.GetPrimAtPath("/Group").GetAttribute("xformOp:translate").Set(Gf.Vec3d(1.0, 2.0, 4.0)),
        lambda: model.GetAttribute("b:gain").Set(2.0),  # after an attribute without a value
        lambda: model.GetAttribute("c:texture").Set(Sdf.AssetPath("stone.png")),
        lambda: model.GetAttribute("d:orient").Set(Gf.Quatf(0.0, 1.0, 0.0, 0.0)),
        lambda: model.GetRelationship("e:pair").SetTargets(["/Group/Model"]),
    ]
    for edit in edits:
        edit()
        after = prim_digest(model, 1.0)
        assert after != before
        before = after


def test_a_prim_digest_is_the_same_in_another_process(tmp_path):
    """Farm workers compute the same keys: no value may be hashed by its address in memory
    (an asset path or a quaternion is an object to numpy)."""
    import subprocess
    import sys

    stage = _digest_stage(tmp_path / "prim.usda")
    script = ("import sys; from pxr import Usd; from celtex.graph.keys import prim_digest; "
              "stage = Usd.Stage.Open(sys.argv[1]); print(prim_digest(stage.GetPrimAtPath('/Group/Model'), 1.0))")
    there = subprocess.run([sys.executable, "-c", script, str(tmp_path / "prim.usda")], capture_output=True, text=True)
    assert there.returncode == 0, there.stderr
    assert there.stdout.strip() == prim_digest(stage.GetPrimAtPath("/Group/Model"), 1.0)


def test_ingredients_hash_the_same_whatever_the_order_they_were_gathered_in():
    one = {"type": "warp", "params": {"f": 2.5, "epsilon": 1e-4}, "inputs": {"a": ["k:o"], "b": []}}
    other = {"inputs": {"b": [], "a": ["k:o"]}, "params": {"epsilon": 1e-4, "f": 2.5}, "type": "warp"}
    assert hash_ingredients(one) == hash_ingredients(other)
    assert hash_ingredients(one) != hash_ingredients({**one, "params": {"f": 2.5, "epsilon": 2e-4}})


# --- keys pinned: a cache stays valid across celtex releases --------------------------------

def _numbers_prim():
    """A typeless prim (no schema attribute or fallback that a USD release may add) holding
    only numbers, a string and a relationship: nothing hashed by a USD object's repr."""
    from pxr import Gf, Vt

    stage = Usd.Stage.CreateInMemory()
    prim = stage.DefinePrim("/Numbers")
    prim.CreateAttribute("points", Sdf.ValueTypeNames.Float3Array).Set(Vt.Vec3fArray([(0, 0, 0), (1, 0, 0), (0, 1, 0.5)]))
    prim.CreateAttribute("widths", Sdf.ValueTypeNames.DoubleArray).Set(Vt.DoubleArray([0.25, 2.0]))
    prim.CreateAttribute("frame", Sdf.ValueTypeNames.Matrix4d).Set(Gf.Matrix4d(2.0))
    prim.CreateAttribute("gain", Sdf.ValueTypeNames.Float).Set(1.5)
    prim.CreateAttribute("count", Sdf.ValueTypeNames.Int).Set(3)
    prim.CreateAttribute("on", Sdf.ValueTypeNames.Bool).Set(True)
    prim.CreateAttribute("name", Sdf.ValueTypeNames.String).Set("ink")
    prim.CreateRelationship("pair").SetTargets(["/Numbers"])
    return stage, prim


def test_keys_are_pinned_so_a_release_keeps_every_cache_valid():
    """How ingredients and prim values become bytes is part of the cache's format: a change
    there (a value hashed by its repr instead of its dtype, shape and bytes, a key of
    another length) silently orphans every entry of every user's cache, and must come with
    a FORMAT bump (provenance.py, which every node key holds) and new values here."""
    stage, prim = _numbers_prim()
    assert prim_digest(prim, 1.0) == "174aa77e29fbdfd3a6e26de7a3d957a580d2c0872b8a53e06ea2f257ea1418d4"
    ingredients = {"type": "warp", "version": 2, "params": {"f": 2.5, "epsilon": 1e-4, "path": Path("/a/b")},
                   "inputs": {"a": ["k:o"]}, "frame": None}
    assert hash_ingredients(ingredients) == "9b1095199a6a41551138ea1f58c4afc4"
