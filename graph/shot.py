"""A shot: a USD layer stack loaded into a validated graph of node instances.

The shot layer holds a ``CeltexShot`` prim (resolution, cache folder, ``CeltexOutput``
children naming terminal outputs and their frame-numbered paths) and the stage's
startTimeCode/endTimeCode as the frame range; it sublayers the graph, markers, model and
camera layers. A node is any prim with a ``node:type`` attribute. Its parameters are
``inputs:*`` attributes (time samples allowed), prim parameters are ``inputs:*``
relationships, and its wires are UsdShade-style connections to an upstream
``outputs:*`` attribute. Validation happens here, before any compute, and names the prim
and attribute at fault.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .declare import NodeType, Param
from .frames import frame_path, is_frame_numbered
from .registry import registry

#: Authored USD types accepted for a declared parameter type.
_COMPATIBLE = {"float": {"float", "double", "half"}, "double": {"float", "double", "half"},
               "float2": {"float2", "double2"}, "float3": {"float3", "double3", "color3f", "vector3f"},
               "color3f": {"color3f", "float3"}}


class ShotError(Exception):
    """An invalid shot (exit code 2); the message lists every problem found."""


@dataclass(frozen=True)
class Wire:
    """One connection into an input: the upstream node's prim path and output name."""

    node: str
    output: str


@dataclass
class Node:
    """A node prim of the shot, with its declared type and its resolved wires."""

    path: str
    type: type[NodeType]
    prim: Any
    wires: dict[str, list[Wire]] = field(default_factory=dict)

    def upstream(self) -> list[str]:
        return [w.node for wires in self.wires.values() for w in wires]


@dataclass(frozen=True)
class ShotOutput:
    """A terminal output: ``node.outputs:output`` is also written to ``path`` (with ####).

    ``path`` is as authored, relative to the output root (``--out``, default
    the shot's folder); :func:`celtex.graph.containment.check_outputs` keeps them inside it.
    """

    name: str
    node: str
    output: str
    path: str  # relative to the output root; one file, without ####, for a per-shot node's output
    prim: str = ""  # the CeltexOutput prim, for messages


@dataclass
class Shot:
    path: Path
    stage: Any
    frames: list[int]
    resolution: tuple[int, int]
    cache_dir: Path
    nodes: dict[str, Node]          # topological order: upstream first
    outputs: list[ShotOutput]
    upgrades: list = field(default_factory=list)  # UpgradeNote per node upgraded in memory
    _masked: dict = field(default_factory=dict, repr=False, compare=False)  # prims -> masked stage

    def neighbour(self, frame: int, offset: int) -> int | None:
        """Frame ``frame + offset`` (an input's ``frame_offset``), or None outside the shot's range."""
        at = int(frame) + offset
        return at if self.frames and self.frames[0] <= at <= self.frames[-1] else None

    # -- parameters at a frame -------------------------------------------------------------

    def param_value(self, node: Node, param: Param, frame: float | None) -> Any:
        """The parameter's value at ``frame`` as plain Python (assets as absolute paths,
        frame numbers substituted; prims as their path string; unset means the default).
        ``frame`` None: the value for the whole shot (a per-shot node's)."""
        from pxr import Usd

        if param.type == "prim":
            rel = node.prim.GetRelationship(f"inputs:{param.name}")
            targets = rel.GetTargets() if rel else []
            return str(targets[0]) if targets else param.default
        attr = node.prim.GetAttribute(f"inputs:{param.name}")
        if not attr or not attr.HasAuthoredValue():
            value = param.default
            layer_dir = self.path.parent
        else:
            time = Usd.TimeCode(frame) if frame is not None else Usd.TimeCode.Default()
            value = to_python(attr.Get(time))
            layer_dir = authoring_layer_dir(attr, time)
        if param.type == "asset" and value:
            value = os.path.normpath(os.path.join(layer_dir, frame_path(str(value), frame) if frame is not None else str(value)))
        return value

    def masked_stage(self, prims: list[str]):
        """The shot's layer stack opened again with only ``prims`` populated (their
        descendants and ancestors too: ``Usd.StagePopulationMask``), for a compute that
        declared it reads those prims; opened once per set of prims."""
        from pxr import Sdf, Usd

        paths = tuple(sorted(set(prims)))
        if paths not in self._masked:
            mask = Usd.StagePopulationMask([Sdf.Path(p) for p in paths])
            stage = Usd.Stage.OpenMasked(self.stage.GetRootLayer(), self.stage.GetSessionLayer(),
                                         self.stage.GetPathResolverContext(), mask)
            stage.SetInterpolationType(self.stage.GetInterpolationType())
            self._masked[paths] = stage
        return self._masked[paths]

    def time_varying_params(self, node: Node) -> list[str]:
        return [p.name for p in node.type.params if p.type != "prim"
                and (a := node.prim.GetAttribute(f"inputs:{p.name}")) and a.GetNumTimeSamples() > 1]

    def output_root(self, out_dir: str | os.PathLike | None = None) -> Path:
        """The folder every output path is relative to: ``out_dir`` (``--out``), or the shot's."""
        return Path(os.path.abspath(out_dir)) if out_dir is not None else self.path.parent

    def output_path(self, out: ShotOutput, frame: float | None, out_dir: Path | None = None) -> Path:
        """Where a terminal output goes for ``frame`` (``frame`` None: a per-shot node's output)."""
        path = frame_path(out.path, frame) if frame is not None else out.path
        return Path(os.path.normpath(self.output_root(out_dir) / path))


def to_python(value: Any) -> Any:
    """USD values as plain JSON-able Python: Gf vectors as lists, Vt arrays as lists."""
    from pxr import Sdf

    if isinstance(value, Sdf.AssetPath):
        return value.path
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if hasattr(value, "__len__") and not isinstance(value, str):
        return [to_python(v) for v in value]
    return str(value)


def authoring_layer_dir(attr, time) -> str:
    """The folder of the strongest layer that holds an opinion for ``attr`` at ``time``, so
    relative asset paths resolve against the layer that wrote them."""
    for spec in attr.GetPropertyStack(time):
        if spec.layer.realPath:
            return os.path.dirname(spec.layer.realPath)
    return os.getcwd()


def prepare_usd():
    """celtex's USD set-up, done before it opens any stage (never at import): the codeless
    schema registered, and the folders plugins ship layers in (``@celtex/standard_graph.usda@``)
    set as ArDefaultResolver's search paths, so a shot names celtex's layers wherever celtex
    is installed. Returns the node-type registry."""
    from pxr import Ar

    from .schema import register_schema_plugin

    global _search_paths
    register_schema_plugin()
    reg = registry()
    paths = [str(p) for p in reg.search_paths]
    if paths != _search_paths:
        Ar.DefaultResolver.SetDefaultSearchPath(paths)
        _search_paths = paths
    return reg


_search_paths: list[str] | None = None


def _open_layer_stack(path: Path) -> tuple[list, list[str]]:
    """Open the shot layer and every sublayer below it, before the stage composes them: a
    missing or unreadable one is named with the layer that lists it (composition would only
    show its consequences, a relationship target that does not exist). Returns the open
    layers (hold them while the stage opens) and the problems."""
    from pxr import Sdf, Tf

    try:
        root = Sdf.Layer.FindOrOpen(str(path))
    except Tf.ErrorException as exc:
        raise ShotError(f"cannot open shot {path}: {exc}") from None
    layers, problems, seen = [root], [], {root.identifier}
    for layer in layers:
        for sub in layer.subLayerPaths:
            identifier = layer.ComputeAbsolutePath(sub)
            try:
                child, why = Sdf.Layer.FindOrOpen(identifier), "not found"
            except Tf.ErrorException as exc:  # "Error in '<function>' at line N in file F : '<what>'"
                child, why = None, str(exc).rsplit(" : ", 1)[-1].strip().strip("'").strip()
            if child is None:
                where = identifier if os.path.isabs(identifier) else \
                    f"searched beside the layer and in {', '.join(_search_paths or []) or 'no search path'}"
                problems.append(f"{layer.realPath or layer.identifier}: sublayer @{sub}@ cannot be opened ({why}; {where})")
            elif child.identifier not in seen:
                seen.add(child.identifier)
                layers.append(child)
    return layers, problems


def load_shot(path: str | os.PathLike, *, cache_dir: str | os.PathLike | None = None,
              node_checks: bool = True) -> Shot:
    """Open and validate a shot layer. Raises :class:`ShotError` listing every problem.

    ``node_checks=False`` leaves out the node types' own checks (``NodeType.validate``, e.g.
    the warp's "no marker pairs yet"), for commands that look at a shot still being set up
    (``celtex markers list``); everything the engine needs is checked all the same.

    Node prims written for older node type versions are upgraded in memory
    (:mod:`celtex.graph.upgrade`); ``Shot.upgrades`` says which.
    """
    from pxr import Tf, Usd

    from .upgrade import apply_upgrades

    path = Path(path).resolve()
    if not path.is_file():
        raise ShotError(f"shot file not found: {path}")
    reg = prepare_usd()
    layers, problems = _open_layer_stack(path)
    if problems:
        raise ShotError(f"invalid shot {path}:\n  " + "\n  ".join(problems))
    try:
        stage = Usd.Stage.Open(layers[0])
    except Tf.ErrorException as exc:
        raise ShotError(f"cannot open shot {path}: {exc}") from None
    del layers
    shot_prims = [p for p in stage.Traverse() if p.GetTypeName() == "CeltexShot"]
    if len(shot_prims) != 1:
        raise ShotError(f"{path}: expected exactly one CeltexShot prim, found {len(shot_prims)}")
    shot_prim = shot_prims[0]
    if not stage.HasAuthoredTimeCodeRange():
        problems.append(f"{path}: the shot layer has no startTimeCode/endTimeCode (the frame range)")
    frames = list(range(int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode()) + 1))
    res = shot_prim.GetAttribute("resolution").Get()
    resolution = (int(res[0]), int(res[1]))
    if min(resolution) < 1:
        problems.append(f"{shot_prim.GetPath()}.resolution must be positive, got {resolution}")
    if cache_dir is None:  # --cache, then $CELTEX_CACHE, then the shot's cacheDir, then beside the shot
        authored = to_python(shot_prim.GetAttribute("cacheDir").Get())  # a string (an asset in older shots)
        cache_dir = os.environ.get("CELTEX_CACHE") or (
            os.path.join(path.parent, authored) if authored else path.parent / ".celtex" / "cache")

    upgrades, seen = [], set()
    while True:  # an upgrade may add node prims (a node type split in two): find and upgrade them in turn
        nodes, typed, node_problems = _typed_nodes(stage, reg)
        new = {p: nodes[p] for p in typed if p not in seen}
        if not new:
            break
        seen.update(new)
        upgrade_problems, notes = apply_upgrades(stage, new, reg)
        problems += upgrade_problems
        upgrades += notes
    problems += node_problems

    resolved: dict[str, Node] = {}
    for prim_path, node_type in typed.items():
        node = Node(prim_path, node_type, nodes[prim_path])
        param_problems = _check_params(node)
        problems += param_problems or (node_type.validate(stage, node.prim) if node_checks else [])
        problems += _resolve_wires(node, nodes, reg)
        resolved[prim_path] = node

    outputs = []
    for child in shot_prim.GetChildren():
        if child.GetTypeName() != "CeltexOutput":
            continue
        targets = child.GetRelationship("source").GetTargets() if child.GetRelationship("source") else []
        out_attr = child.GetAttribute("path")
        out_path = to_python(out_attr.Get()) if out_attr else None  # a string (an asset in older shots)
        where = f"{child.GetPath()}"
        if len(targets) != 1 or not targets[0].IsPropertyPath() or not targets[0].name.startswith("outputs:"):
            problems.append(f"{where}.source must target one node output like </Graph/Composite.outputs:frame>")
            continue
        node_path, output = str(targets[0].GetPrimPath()), targets[0].name[len("outputs:"):]
        node = resolved.get(node_path)
        if node is None or output not in {o.name for o in node.type.outputs}:
            problems.append(f"{where}.source: {targets[0]} is not an output of a node")
            continue
        if not out_path:
            problems.append(f"{where}.path is empty")
            continue
        sheet = child.GetAttribute("sheet")
        if sheet and sheet.HasAuthoredValue():
            problems.append(f"{where}.sheet: contact sheets are a node now: connect a contact_sheet node's inputs:rows "
                            f"to the rows and give its outputs:sheet a CeltexOutput of its own (as nodes/standard_graph.usda "
                            f"and the sample shots do)")
            continue
        if node.type.per_shot and is_frame_numbered(out_path):
            problems.append(f"{where}.path: {out_path} is frame-numbered, but {node_path} runs once per shot: "
                            "its output is one file")
            continue
        outputs.append(ShotOutput(child.GetName(), node_path, output, out_path, where))
    problems += _unreadable_frames(resolved, outputs, frames)
    if problems:
        raise ShotError("invalid shot " + str(path) + ":\n  " + "\n  ".join(problems))
    order = _topological_order(resolved)
    return Shot(path, stage, frames, resolution, Path(cache_dir), {p: resolved[p] for p in order}, outputs, upgrades)


def upstream_closure(nodes: dict[str, Node], paths: list[str]) -> set[str]:
    """``paths`` and every node of ``nodes`` they pull on."""
    needed: set[str] = set()
    stack = list(paths)
    while stack:
        if (path := stack.pop()) not in needed and path in nodes:
            needed.add(path)
            stack += nodes[path].upstream()
    return needed


def _unreadable_frames(nodes: dict[str, Node], outputs: list[ShotOutput], frames: list[int]) -> list[str]:
    """The wired inputs read at another frame (``Input.frame_offset``) that no frame of the shot
    can read, the shot being too short, of the nodes its outputs need (every node when it names
    none): a shot that asks for motion vectors of a single frame cannot be made."""
    if not frames:  # no frame range: reported already
        return []
    needed = upstream_closure(nodes, [o.node for o in outputs] if outputs else list(nodes))
    problems = []
    for path in sorted(needed):
        node = nodes[path]
        for inp in node.type.inputs:
            if inp.frame_offset and node.wires.get(inp.name) and abs(inp.frame_offset) >= len(frames):
                asked = [o.prim for o in outputs if o.node == path] or [f"the outputs downstream of {path}"]
                span = f"frame {frames[0]}" if len(frames) == 1 else f"frames {frames[0]}-{frames[-1]}"
                problems.append(
                    f"{path}.inputs:{inp.name} ({node.type.name}) is read at frame N{inp.frame_offset:+d}, which no frame "
                    f"of the shot has (it has {span} only): {node.type.name} needs a shot of {abs(inp.frame_offset) + 1} "
                    f"frames or more; lengthen the frame range or remove {', '.join(asked)}")
    return problems


def _typed_nodes(stage, reg) -> tuple[dict, dict[str, type[NodeType]], list[str]]:
    """The node prims of ``stage`` (those with ``node:type``), the node type of each one of
    known type that authors a version this celtex has, and the problems of the others."""
    from .upgrade import VERSION_ATTR

    problems = []
    nodes = {str(p.GetPath()): p for p in stage.Traverse() if p.HasAttribute("node:type")}
    typed: dict[str, type[NodeType]] = {}
    for prim_path, prim in nodes.items():
        type_name = prim.GetAttribute("node:type").Get()
        node_type = reg.get(type_name)
        if node_type is None:
            problems.append(f"{prim_path}.node:type: unknown node type {type_name!r} (known: {', '.join(reg.names()) or 'none'})")
            continue
        version_attr = prim.GetAttribute(VERSION_ATTR)
        if not version_attr or not version_attr.HasAuthoredValue():
            problems.append(f"{prim_path}.{VERSION_ATTR}: missing; author the {type_name} version the node was "
                            f"written for (uniform int {VERSION_ATTR} = {node_type.version} for this celtex)")
            continue
        if version_attr.Get() > node_type.version:
            problems.append(f"{prim_path}.{VERSION_ATTR}: the shot needs {type_name} v{version_attr.Get()}, "
                            f"this celtex has v{node_type.version}; install a newer celtex")
            continue
        typed[prim_path] = node_type
    return nodes, typed, problems


def _check_params(node: Node) -> list[str]:
    problems = []
    declared = {p.name: p for p in node.type.params}
    wired = {i.name for i in node.type.inputs}
    for prop in node.prim.GetAuthoredPropertiesInNamespace("inputs"):
        name = prop.GetName()[len("inputs:"):]
        if name not in declared and name not in wired:
            problems.append(f"{node.path}.{prop.GetName()}: {node.type.name} has no input or parameter {name!r}")
    for p in node.type.params:
        where = f"{node.path}.inputs:{p.name}"
        if p.type == "prim":
            rel = node.prim.GetRelationship(f"inputs:{p.name}")
            targets = rel.GetTargets() if rel else []
            if not targets and p.default is None:
                problems.append(f"{where}: required prim relationship is missing")
            for t in targets:
                if not node.prim.GetStage().GetPrimAtPath(t):
                    problems.append(f"{where}: target {t} does not exist on the stage")
            continue
        attr = node.prim.GetAttribute(f"inputs:{p.name}")
        if not attr or not attr.HasAuthoredValue():
            continue
        authored = str(attr.GetTypeName())
        if authored != p.type and authored not in _COMPATIBLE.get(p.type, ()):
            problems.append(f"{where}: wrong parameter type {authored}, expected {p.type}")
            continue
        if attr.GetNumTimeSamples() and not p.animatable:
            problems.append(f"{where}: {p.name} is not animatable but has time samples")
        samples = attr.GetTimeSamples() or [None]
        from pxr import Usd
        for t in samples:
            value = to_python(attr.Get(Usd.TimeCode(t) if t is not None else Usd.TimeCode.Default()))
            problems += _check_value(where, p, value, t)
    return problems


def _check_value(where: str, p: Param, value: Any, t) -> list[str]:
    at = f" at frame {t:g}" if t is not None else ""
    if p.range and isinstance(value, (int, float)):
        lo, hi = p.range
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            return [f"{where}{at}: {value!r} is outside the range [{lo}, {hi}]"]
    if p.choices and value not in p.choices:
        return [f"{where}{at}: {value!r} is not one of {', '.join(p.choices)}"]
    return []


def _resolve_wires(node: Node, nodes: dict, reg) -> list[str]:
    problems = []
    for inp in node.type.inputs:
        where = f"{node.path}.inputs:{inp.name}"
        attr = node.prim.GetAttribute(f"inputs:{inp.name}")
        sources = attr.GetConnections() if attr else []
        if not sources:
            if not inp.optional:
                problems.append(f"{where}: required input is not connected")
            continue
        if len(sources) > 1 and not inp.multiple:
            problems.append(f"{where}: takes one connection, has {len(sources)}")
        wires = []
        for src in sources:
            src_prim, out = str(src.GetPrimPath()), src.name
            upstream = nodes.get(src_prim)
            up_type = reg.get(upstream.GetAttribute("node:type").Get()) if upstream else None
            outs = {o.name: o for o in up_type.outputs} if up_type else {}
            if not out.startswith("outputs:") or out[len("outputs:"):] not in outs:
                problems.append(f"{where}: connection to missing output {src}")
                continue
            kind = outs[out[len("outputs:"):]].kind
            if up_type.per_shot:
                problems.append(f"{where}: {src} is the output of a node that runs once per shot, after every frame; "
                                "only a CeltexOutput may take it")
                continue
            if not inp.takes(kind):
                problems.append(f"{where} takes {inp.kinds_text}, but is connected to {src}, which is {kind}")
                continue
            wires.append(Wire(src_prim, out[len("outputs:"):]))
        node.wires[inp.name] = wires
    return problems


def _topological_order(nodes: dict[str, Node]) -> list[str]:
    order: list[str] = []
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(path: str, trail: list[str]) -> None:
        if state.get(path) == 2:
            return
        if state.get(path) == 1:
            cycle = trail[trail.index(path):] + [path]
            hops = [f"{a}.inputs:{_input_towards(nodes[a], b)}" for a, b in zip(cycle, cycle[1:])]
            raise ShotError("invalid shot: cycle in the graph: " + " -> ".join(hops) + f" -> {path}")
        state[path] = 1
        for up in nodes[path].upstream():
            visit(up, trail + [path])
        state[path] = 2
        order.append(path)

    for p in sorted(nodes):
        visit(p, [])
    return order


def _input_towards(node: Node, upstream: str) -> str:
    return next(name for name, wires in node.wires.items() if any(w.node == upstream for w in wires))
