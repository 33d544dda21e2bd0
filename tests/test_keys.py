"""Cache keys and what compute sees, for every registered node type (Gaffer's
assertHashesValid, tests/hashes_valid.py): each declared parameter, input and read prim
changes the key; nothing undeclared does, and compute does not see it. A node type that reads
a prim it never declared is refused by the same check."""

import shutil

import pytest
from pxr import Sdf, Usd
from hashes_valid import check_hashes_valid
from sample_shots import copy_sample_shot
from toy_nodes import ToyPeek, ToyPeekAround
from test_fallible import write as write_fallible_shot
from test_messages import SHOT as WARNING_SHOT
from toy_shot import write_toy_shot

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import make_plan, make_shot_plan
from celtex.graph.registry import registry
from celtex.graph.shot import Node, load_shot


@pytest.fixture(scope="module")
def shots(tmp_path_factory):
    """The ball (every celtex node type) and the toy shots (every toy type), frames 1-2
    rendered: their tasks for frame 1, and their per-shot tasks, by node type."""
    folder = tmp_path_factory.mktemp("shots")
    (folder / "warning").mkdir()
    (folder / "warning" / "shot.usda").write_text(WARNING_SHOT)
    tasks = {}
    for path in (copy_sample_shot("ball", folder), write_toy_shot(folder / "toy", frames=2, per_shot=True),
                 folder / "warning" / "shot.usda", write_fallible_shot(folder / "fallible", fail_frame=-1)):
        assert main(["render", str(path), "--frames", "1-2", "--quiet"]) == 0
        shot = load_shot(path)
        cache = Cache(shot.cache_dir)
        planned = [*make_plan(shot, [1], cache).tasks.values(), *make_shot_plan(shot, cache, {}).tasks.values()]
        for task in planned:
            tasks.setdefault(task.node_type, (shot, cache, task))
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
