"""Node prims written for an older node type version, upgraded (OpenTimelineIO's schema upgrades).

Every node prim authors ``node:typeVersion``: the version of its type it was written for. A
plugin registers an upgrade function per (node type, from-version)
(:meth:`~celtex.graph.registry.Registry.register_upgrade`), which rewrites one layer's
opinions of a node prim (an ``Sdf.PrimSpec``) from that version to the next. When a shot is
loaded, the chain from the authored version to the installed one is applied to every layer's
opinion of the prim, in memory: the shot renders as the installed celtex means it, and the
render summary says so. ``celtex upgrade SHOT`` writes the same edits into the layers that
hold those opinions (keeping a backup of each) and into no other layer.

Where a version changed what a node delivers (an output renamed, or moved to a node split
off), an output upgrade per (node type, from-version)
(:meth:`~celtex.graph.registry.Registry.register_output_upgrade`) rewrites one layer's
opinion of each ``CeltexOutput`` whose source is such a node. An upgrade function reaches
the whole layer through ``spec.layer``; the helpers below define a node split off beside the
old one and move parameters to it.

The version of one layer's opinion is the ``node:typeVersion`` that layer authors or, where it
authors none (an ``over`` that sets a parameter), the prim's composed version. ``celtex new``
writes the version into the overs of the shot layer, so the shot's own overrides are upgraded
even when the standard graph layer it sublayers came already upgraded with celtex.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

VERSION_ATTR = "node:typeVersion"


@dataclass(frozen=True)
class UpgradeNote:
    """A node upgraded in memory: what ``celtex upgrade`` would write, and where."""

    node: str
    type_name: str
    from_version: int
    to_version: int
    layers: tuple[str, ...]  # real paths of the layers whose opinions were upgraded

    def __str__(self) -> str:
        where = ", ".join(Path(p).name for p in self.layers)
        return (f"{self.node} ({self.type_name}) v{self.from_version} -> v{self.to_version} upgraded in memory; "
                f"run `celtex upgrade` to write it into {where}")


#: Upgrades applied in memory to layers not saved since, by layer identifier: a stage opened
#: again in this process over the same (still upgraded) layers reports them too.
_PENDING: dict[str, list[UpgradeNote]] = {}


def spec_version(spec) -> int | None:
    """The ``node:typeVersion`` one layer's prim spec authors, or None."""
    prop = spec.properties.get(VERSION_ATTR)
    return prop.default if prop is not None and prop.HasDefaultValue() else None


def apply_upgrades(stage, node_prims: dict, reg) -> tuple[list[str], list[UpgradeNote]]:
    """Upgrade, in memory, every node prim whose opinions are older than its installed type,
    and the ``CeltexOutput`` opinions whose source is such a node (output upgrades).

    ``node_prims`` maps prim path to prim for nodes of known type with an authored version.
    An output opinion's version is the node's ``node:typeVersion`` its layer authors, or the
    node's composed version. Returns the problems (an opinion newer than the installed type,
    an upgrade that raised) and a note per upgraded node, those applied earlier in this
    process included. An upgrade may add node prims (a node type split in two): the caller
    finds them and upgrades them in turn.
    """
    from pxr import Sdf

    for layer in stage.GetUsedLayers():
        if not layer.dirty:  # read again from disk since, or saved: nothing of it is pending
            _PENDING.pop(layer.identifier, None)
    # read everything composed before the first edit: an upgrade changes what composes
    outputs_of: dict[str, list] = {}
    for prim in stage.Traverse():
        if prim.GetTypeName() == "CeltexOutput" and (rel := prim.GetRelationship("source")):
            for target in rel.GetTargets():
                outputs_of.setdefault(str(target.GetPrimPath()), []).append(prim)
    strength = {layer.identifier: i for i, layer in enumerate(stage.GetLayerStack())}
    work = []
    for path, prim in node_prims.items():
        node_type = reg.get(prim.GetAttribute("node:type").Get())
        composed = prim.GetAttribute(VERSION_ATTR).Get()
        outputs = [spec for out in outputs_of.get(path, ()) for spec in out.GetPrimStack()]
        work.append((path, node_type, composed, list(prim.GetPrimStack()), outputs))

    problems: list[str] = []
    notes: list[UpgradeNote] = []
    with Sdf.ChangeBlock():
        for path, node_type, composed, specs, output_specs in work:
            name, current, node = node_type.name, node_type.version, Sdf.Path(path)
            steps = []  # (opinion, its version, the functions upgrading it, where it is, authors a version)
            for spec in specs:
                own = spec_version(spec)
                version = own if own is not None else composed
                where = f"{spec.layer.identifier}: {path}.{VERSION_ATTR}"
                if version > current:
                    problems.append(f"{where}: written for {name} v{version}, this celtex has v{current}; "
                                    "install a newer celtex")
                elif version < current:
                    steps.append((spec, version, reg.upgrades(name, version, current), where, own is not None))
            for spec in output_specs:
                node_spec = spec.layer.GetPrimAtPath(node)
                own = spec_version(node_spec) if node_spec else None
                version = own if own is not None else composed
                functions = [lambda out, fn=fn: fn(out, node) for fn in reg.output_upgrades(name, version, current)]
                if functions:  # an output opinion changes only where an output upgrade rewrites it
                    steps.append((spec, version, functions, f"{spec.layer.identifier}: {spec.path} (source {path})", False))
            oldest, layers = current, []
            for spec, version, functions, where, authors_version in steps:
                try:
                    for upgrade in functions:
                        upgrade(spec)
                except Exception as exc:  # a plugin's upgrade function: report it, never half-load
                    problems.append(f"{where}: upgrading {name} v{version} -> v{current} failed: "
                                    f"{type(exc).__name__}: {exc}")
                    continue
                if authors_version:
                    spec.properties[VERSION_ATTR].default = current
                oldest = min(oldest, version)
                layers.append(spec.layer)
            if layers:
                layers.sort(key=lambda layer: strength.get(layer.identifier, len(strength)))
                note = UpgradeNote(path, name, oldest, current,
                                   tuple(dict.fromkeys(layer.realPath or layer.identifier for layer in layers)))
                notes.append(note)
                for layer in layers:
                    _PENDING.setdefault(layer.identifier, []).append(note)
    for layer in stage.GetUsedLayers():
        notes += [n for n in _PENDING.get(layer.identifier, ()) if n not in notes and n.node in node_prims]
    return problems, notes


def write_upgrades(shot) -> list[tuple[Path, Path]]:
    """Save the layers of ``shot`` that hold opinions upgraded in memory, each after copying
    it to a backup beside it (``shot.usda.bak``, then ``.bak.1`` …). Returns (layer, backup)
    per layer written. The layers celtex and its plugins ship (found on the registry's search
    paths, such as ``@celtex/standard_graph.usda@``) are never written: they belong to the
    installed package, which keeps them at its own versions."""
    from .registry import registry

    shipped = [Path(p).resolve() for p in registry().search_paths]
    written = []
    for layer in shot.stage.GetUsedLayers():
        if layer.identifier not in _PENDING or not layer.dirty:
            continue
        if not layer.realPath:
            raise OSError(f"cannot write the upgrade of {layer.identifier}: it is not a file")
        path = Path(layer.realPath)
        if any(path.resolve().is_relative_to(root) for root in shipped):
            continue
        backup = path.with_name(path.name + ".bak")
        n = 0
        while backup.exists():
            n += 1
            backup = path.with_name(f"{path.name}.bak.{n}")
        shutil.copy2(path, backup)
        if not layer.Save():
            raise OSError(f"cannot write {path} (its backup is {backup})")
        del _PENDING[layer.identifier]
        written.append((path, backup))
    return written


def rename_input(spec, old: str, new: str) -> None:
    """For upgrade functions: rename a node's ``inputs:<old>`` to ``inputs:<new>`` in one
    layer's opinion (its value, time samples and connections move with it)."""
    prop = spec.properties.get(f"inputs:{old}")
    if prop is not None:
        prop.name = f"inputs:{new}"


def define_node(layer, path, type_name: str, version: int, usd_type: str):
    """For upgrade functions: define a new node prim at ``path`` in ``layer`` (a node type
    split in two: the new half beside the old), written for ``version`` of ``type_name``, the
    form the upgrade writes; a later step of that type upgrades it in turn. Returns its
    ``Sdf.PrimSpec``. A path the layer already holds is refused: nothing authored is replaced."""
    from pxr import Sdf

    path = Sdf.Path(path)
    if layer.GetPrimAtPath(path):
        raise ValueError(f"cannot add the {type_name} node {path}: the layer already has a prim there")
    spec = Sdf.CreatePrimInLayer(layer, path)
    spec.specifier, spec.typeName = Sdf.SpecifierDef, usd_type
    Sdf.AttributeSpec(spec, "node:type", Sdf.ValueTypeNames.Token, Sdf.VariabilityUniform).default = type_name
    Sdf.AttributeSpec(spec, VERSION_ATTR, Sdf.ValueTypeNames.Int, Sdf.VariabilityUniform).default = version
    return spec


def connect(spec, input_name: str, source) -> None:
    """For upgrade functions: wire ``inputs:<input_name>`` of a node prim spec to ``source``
    (an upstream ``outputs:*`` property path)."""
    from pxr import Sdf

    attr = spec.properties.get(f"inputs:{input_name}") or Sdf.AttributeSpec(
        spec, f"inputs:{input_name}", Sdf.ValueTypeNames.Token)
    attr.connectionPathList.explicitItems = [Sdf.Path(source)]


def add_output(spec, name: str) -> None:
    """For upgrade functions: declare ``outputs:<name>`` on a node prim spec."""
    from pxr import Sdf

    if f"outputs:{name}" not in spec.properties:
        Sdf.AttributeSpec(spec, f"outputs:{name}", Sdf.ValueTypeNames.Token)


def remove_property(spec, name: str) -> None:
    """For upgrade functions: remove ``name`` (e.g. an output a version no longer has) from
    one layer's opinion of a prim, where that layer authors it."""
    prop = spec.properties.get(name)
    if prop is not None:
        spec.RemoveProperty(prop)


def move_inputs(spec, names, to_path, type_name: str, version: int) -> None:
    """For upgrade functions: move the ``inputs:<name>`` opinions ``spec``'s layer authors to
    the node prim at ``to_path`` in the same layer (an ``over`` there, recording ``version``
    of ``type_name`` where it creates one), values, time samples and connections with them:
    parameters that moved to another node keep the artist's values."""
    from pxr import Sdf

    moving = [spec.properties[f"inputs:{n}"] for n in names if f"inputs:{n}" in spec.properties]
    if not moving:
        return
    layer, to_path = spec.layer, Sdf.Path(to_path)
    target = layer.GetPrimAtPath(to_path)
    if not target:
        target = Sdf.CreatePrimInLayer(layer, to_path)
        Sdf.AttributeSpec(target, VERSION_ATTR, Sdf.ValueTypeNames.Int, Sdf.VariabilityUniform).default = version
    for prop in moving:
        if prop.name in target.properties:
            raise ValueError(f"cannot move {spec.path}.{prop.name} to {to_path}: {type_name} there has it already")
        if not Sdf.CopySpec(layer, prop.path, layer, to_path.AppendProperty(prop.name)):
            raise ValueError(f"cannot copy {prop.path} to {to_path}")
        spec.RemoveProperty(prop)


def retarget(spec, relationship: str, old, new) -> None:
    """For output upgrades: where one layer's opinion of ``relationship`` targets ``old``, it
    targets ``new`` instead (a node output that moved)."""
    from pxr import Sdf

    rel = spec.relationships.get(relationship)
    if rel is not None:
        rel.targetPathList.ReplaceItemEdits(Sdf.Path(old), Sdf.Path(new))
