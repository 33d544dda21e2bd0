"""Node prims written for an older node type version, upgraded (OpenTimelineIO's schema upgrades).

Every node prim authors ``node:typeVersion``: the version of its type it was written for. A
plugin registers an upgrade function per (node type, from-version)
(:meth:`~celtex.graph.registry.Registry.register_upgrade`), which rewrites one layer's
opinions of a node prim (an ``Sdf.PrimSpec``) from that version to the next. When a shot is
loaded, the chain from the authored version to the installed one is applied to every layer's
opinion of the prim, in memory: the shot renders as the installed celtex means it, and the
render summary says so. ``celtex upgrade SHOT`` writes the same edits into the layers that
hold those opinions (keeping a backup of each) and into no other layer.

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
    """Upgrade, in memory, every node prim whose opinions are older than its installed type.

    ``node_prims`` maps prim path to prim for nodes of known type with an authored version.
    Returns the problems (an opinion newer than the installed type, an upgrade that raised)
    and a note per upgraded node, those applied earlier in this process included.
    """
    from pxr import Sdf

    for layer in stage.GetUsedLayers():
        if not layer.dirty:  # read again from disk since, or saved: nothing of it is pending
            _PENDING.pop(layer.identifier, None)
    problems: list[str] = []
    notes: list[UpgradeNote] = []
    with Sdf.ChangeBlock():
        for path, prim in node_prims.items():
            node_type = reg.get(prim.GetAttribute("node:type").Get())
            composed, current = prim.GetAttribute(VERSION_ATTR).Get(), node_type.version
            oldest, layers = current, []
            for spec in prim.GetPrimStack():
                own = spec_version(spec)
                version = own if own is not None else composed
                where = f"{spec.layer.identifier}: {path}.{VERSION_ATTR}"
                if version > current:
                    problems.append(f"{where}: written for {node_type.name} v{version}, this celtex has "
                                    f"v{current}; install a newer celtex")
                    continue
                if version == current:
                    continue
                try:
                    for upgrade in reg.upgrades(node_type.name, version, current):
                        upgrade(spec)
                except Exception as exc:  # a plugin's upgrade function: report it, never half-load
                    problems.append(f"{where}: upgrading {node_type.name} v{version} -> v{current} failed: "
                                    f"{type(exc).__name__}: {exc}")
                    continue
                if own is not None:
                    spec.properties[VERSION_ATTR].default = current
                oldest = min(oldest, version)
                layers.append(spec.layer)
            if layers:
                note = UpgradeNote(path, node_type.name, oldest, current,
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
    per layer written."""
    written = []
    for layer in shot.stage.GetUsedLayers():
        if layer.identifier not in _PENDING or not layer.dirty:
            continue
        if not layer.realPath:
            raise OSError(f"cannot write the upgrade of {layer.identifier}: it is not a file")
        path = Path(layer.realPath)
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
