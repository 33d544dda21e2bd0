"""Gaffer's ``assertHashesValid`` for celtex: a node's key changes with everything it
declares and with nothing else, and its compute reads nothing else.

:func:`check_hashes_valid` takes one planned task of a real shot whose upstream entries are in
the cache, and computes its key again, through the engine's own ``node_ingredients``, after
each perturbation of what the node declares — every parameter, every input's upstream key,
every prim it names (moved to an identical copy elsewhere, given a new attribute, a
descendant given one) — where the key must change; and after perturbing what it does not
declare — its own prim's path, and every prim of the stage outside the declared prims (with
their ancestors and descendants) blocked: attributes blocked, relationships emptied, prims
deactivated, in the shot's root layer (in memory) — where the key must not change. Then it
runs the node's compute twice, through the engine's own ``compute_context``: as the shot is,
and with the undeclared prims blocked. Compute must succeed both times and write the same
bytes, and the stage it is handed must hold the declared prims and nothing else. Any failure
raises AssertionError saying which.

A compute that reads a prim it never declared fails here either way it reads it: through the
stage it is handed (the prim is not on it), or around it, by opening the layers again (the
prim is blocked for the second run, so the output differs or compute fails).
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

from pxr import Sdf, Usd

from celtex.graph.evaluate import Task, compute_context, declared_prims
from celtex.graph.keys import hash_ingredients, node_ingredients
from celtex.graph.shot import Node, Shot

PROBE = "celtex:hashProbe"


def perturbed(param, value):
    """A value of ``param``'s type that differs from ``value`` and stays in its range."""
    lo, hi = param.range or (None, None)
    if param.type == "bool":
        return not value
    if param.type in ("int", "float", "double"):
        step = 1 if param.type == "int" else 0.5 * (abs(value) or 1.0)
        new = value + step
        if hi is not None and new > hi:
            new = value - step if lo is None or value - step >= lo else (lo + hi) / 2
        return type(value)(new)
    if param.choices:
        return next(c for c in param.choices if c != value)
    if param.type in ("string", "token"):
        return (value or "") + "x"
    if param.type in ("int2", "float2", "float3", "color3f"):
        return (value[0] + 1, *value[1:])
    if param.type.endswith("[]"):
        return list(value) + [list(value)[-1] if value else ("x" if param.type in ("string[]", "token[]") else 1)]
    raise AssertionError(f"no perturbation for parameter type {param.type}")


def _key(shot: Shot, node: Node, task: Task, digest, upstream: dict | None = None) -> str:
    extra = {"frames": list(task.frames)} if task.frame is None else {}
    ingredients, _ = node_ingredients(shot, node, task.frame, task.ingredients["inputs"] if upstream is None else upstream,
                                      digest, **extra)
    return hash_ingredients(ingredients)


def _changes(name: str, shot: Shot, node: Node, task: Task, digest, edit) -> None:
    """``edit(stage)`` in the session layer must change the key; the edit is undone after."""
    session = shot.stage.GetSessionLayer()
    try:
        with Usd.EditContext(shot.stage, session):
            edit(shot.stage)
        assert _key(shot, node, task, digest) != task.key, f"{node.type.name}: perturbing {name} leaves the key unchanged"
    finally:
        session.Clear()


def _set_param(prim, param, value):
    attr = prim.GetAttribute(f"inputs:{param.name}")
    if not attr:
        attr = prim.CreateAttribute(f"inputs:{param.name}", Sdf.ValueTypeNames.Find(param.type))
    attr.Set(Sdf.AssetPath(value) if param.type == "asset" else value)


@contextmanager
def _undeclared_blocked(stage, keep: list[str]):
    """Every prim that is neither in ``keep`` (with its descendants) nor an ancestor of one:
    its attributes blocked, its relationships emptied, the prim deactivated — authored in the
    shot's root layer, in memory, so that a stage opened again on the shot's layers sees it
    too; the root layer's content is put back after."""
    root = stage.GetRootLayer()
    backup = Sdf.Layer.CreateAnonymous("backup.usda")
    backup.TransferContent(root)
    kept = [Sdf.Path(p) for p in keep]
    undeclared = []
    prims = iter(Usd.PrimRange.AllPrims(stage.GetPseudoRoot()))
    next(prims)  # the pseudo-root
    for prim in prims:
        path = prim.GetPath()
        if any(path.HasPrefix(k) for k in kept):
            prims.PruneChildren()
        elif not any(k.HasPrefix(path) for k in kept):
            undeclared.append(prim)
            prims.PruneChildren()
    try:
        with Usd.EditContext(stage, root):
            for prim in undeclared:
                for attr in prim.GetAttributes():
                    attr.Block()
                for rel in prim.GetRelationships():
                    rel.SetTargets([])
                prim.SetActive(False)
        yield [str(p.GetPath()) for p in undeclared]
    finally:
        root.TransferContent(backup)


def _compute(shot: Shot, node: Node, task: Task, inputs: dict, folder: Path, run: str, when: str) -> dict[str, bytes]:
    """The bytes of each output of ``task``'s compute, through the engine's context."""
    folder.mkdir(parents=True, exist_ok=True)
    outputs = {o.name: folder / f"{run}.{o.name}{o.extension}" for o in node.type.outputs}
    ctx = compute_context(shot, task, inputs, outputs)
    try:
        node.type().compute(ctx)
    except Exception as exc:
        raise AssertionError(f"{node.type.name}: compute failed {when}: {type(exc).__name__}: {exc}") from exc
    return {name: path.read_bytes() for name, path in outputs.items()}


def check_hashes_valid(shot: Shot, cache, task: Task, workdir: Path) -> None:
    """Raise AssertionError unless ``task``'s key and compute cover exactly what its node
    declares (see the module's docstring). ``task`` comes from the engine's plan of ``shot``,
    its upstream entries committed in ``cache``; ``workdir`` is an empty scratch folder."""
    node = shot.nodes[task.node]
    digest = cache.digests.digest
    assert not shot.stage.GetSessionLayer().rootPrims, "the shot's session layer must start empty"
    assert _key(shot, node, task, digest) == task.key, f"{node.type.name}: the key is not the plan's"

    for p in node.type.params:  # every declared parameter
        if p.type == "prim":
            target = task.params[p.name]
            if not target:
                continue
            copy = f"/CeltexHashProbe_{p.name}"

            def retarget(stage, p=p, copy=copy, target=target):
                stage.DefinePrim(copy).GetReferences().AddInternalReference(target)
                node.prim.GetRelationship(f"inputs:{p.name}").SetTargets([copy])

            _changes(f"inputs:{p.name} (an identical prim at {copy})", shot, node, task, digest, retarget)
            below = [q.GetPath() for q in Usd.PrimRange(shot.stage.GetPrimAtPath(target))]
            for where in {below[0], below[-1]}:  # the prim, and a prim below it where it has any
                _changes(f"an attribute of {where} (inputs:{p.name} is {target})", shot, node, task, digest,
                         lambda stage, where=where: stage.GetPrimAtPath(where).CreateAttribute(
                             PROBE, Sdf.ValueTypeNames.Float).Set(1.0))
        elif p.type == "asset":
            other = workdir / f"perturbed_{p.name}.bin"
            other.write_bytes(b"not the file the node read")
            _changes(f"the file of inputs:{p.name}", shot, node, task, digest,
                     lambda stage, p=p, other=other: _set_param(node.prim, p, str(other)))
        else:
            value = perturbed(p, task.params[p.name])
            _changes(f"inputs:{p.name} ({task.params[p.name]!r} -> {value!r})", shot, node, task, digest,
                     lambda stage, p=p, value=value: _set_param(node.prim, p, value))
    for name, wires in task.ingredients["inputs"].items():  # every declared input
        upstream = {**task.ingredients["inputs"], name: [f"perturbed-{w}" for w in wires]}
        assert _key(shot, node, task, digest, upstream) != task.key, \
            f"{node.type.name}: a different upstream on inputs:{name} leaves the key unchanged"

    # not the node's own name: an identical node elsewhere has the same key
    session = shot.stage.GetSessionLayer()
    try:
        with Usd.EditContext(shot.stage, session):
            twin = shot.stage.DefinePrim("/CeltexHashProbeTwin")
            twin.GetReferences().AddInternalReference(node.path)
        assert _key(shot, Node(str(twin.GetPath()), node.type, twin, node.wires), task, digest) == task.key, \
            f"{node.type.name}: the key depends on the node's prim path"
    finally:
        session.Clear()

    # what it reads: its upstream entries' files, the declared prims on the stage
    inputs = {name: [cache.lookup(t, k).files[o] for t, k, o in wires] for name, wires in task.inputs.items()}
    declared = declared_prims(node.type, task.params)
    as_is = _compute(shot, node, task, inputs, workdir, "as-is",
                     f"on the stage masked to its declared prims {declared}")
    handed = compute_context(shot, task, inputs, {}).stage()
    on_stage = [str(q.GetPath()) for q in Usd.PrimRange.AllPrims(handed.GetPseudoRoot())][1:]
    stray = [q for q in on_stage if not any(Sdf.Path(q).HasPrefix(d) or Sdf.Path(d).HasPrefix(q) for d in declared)]
    assert not stray, f"{node.type.name}: the stage handed to compute holds undeclared prims {stray[:5]}"
    assert all(handed.GetPrimAtPath(d) for d in declared), f"{node.type.name}: a declared prim is not on its stage"

    with _undeclared_blocked(shot.stage, declared + [node.path]) as blocked:
        assert blocked, "nothing undeclared to perturb"
        assert _key(shot, node, task, digest) == task.key, \
            f"{node.type.name}: blocking the prims it does not declare changes its key"
        without = _compute(shot, node, task, inputs, workdir, "blocked",
                           "when the prims it does not declare are blocked")
    changed = [name for name in as_is if as_is[name] != without[name]]
    assert not changed, f"{node.type.name}: outputs {changed} change when the prims it does not declare are blocked"
