"""The node-type registry: filled by ``celtex.nodes`` and by third-party plugins.

The engine never imports a concrete node. Node types arrive through the entry-point group
``celtex.node_types`` (celtex's own stages are one entry there, a studio's package another),
each entry a callable that receives the :class:`Registry` and registers its types. For quick
studio tools and tests, ``CELTEX_NODE_MODULES`` may also name modules (comma-separated)
whose ``register(registry)`` function is called. A plugin that cannot be loaded is a
:class:`PluginError` naming it and the cause (a usage error, exit 2).

Beside node types, a plugin registers the folders it ships USD layers in (USD search paths,
so a shot names ``@celtex/standard_graph.usda@`` instead of an installed path) and the
upgrade functions of its node types: ``register_upgrade("warp", 1, fn)`` rewrites a node's
opinions written for warp v1 into v2's, and ``register_output_upgrade("composite", 1, fn)``
the shot's ``CeltexOutput`` opinions delivering an output v1 had and v2 has not (see
:mod:`celtex.graph.upgrade`).
"""

from __future__ import annotations

import importlib
import os
from importlib.metadata import entry_points
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from .declare import NodeType

ENTRY_POINT_GROUP = "celtex.node_types"
ENV_MODULES = "CELTEX_NODE_MODULES"


class PluginError(Exception):
    """A node-type plugin (entry point or ``CELTEX_NODE_MODULES`` module) that cannot be loaded."""


#: An upgrade function: rewrites one layer's opinions of a node prim (an ``Sdf.PrimSpec``)
#: from one type version to the next.
Upgrade = Callable[[object], None]
#: An output upgrade: rewrites one layer's opinions of a ``CeltexOutput`` prim (an
#: ``Sdf.PrimSpec``) whose source is a node (its ``Sdf.Path``) of the type, from one type
#: version to the next.
OutputUpgrade = Callable[[object, object], None]


class Registry:
    """Node types by name, the USD search paths of their layers, and their upgrades."""

    def __init__(self) -> None:
        self._types: dict[str, type[NodeType]] = {}
        self._origin: dict[str, str] = {}
        self._upgrades: dict[tuple[str, int], Upgrade] = {}
        self._output_upgrades: dict[tuple[str, int], OutputUpgrade] = {}
        #: Folders searched for search-path asset paths (``@celtex/standard_graph.usda@``).
        self.search_paths: list[Path] = []
        #: The graph layer ``celtex new`` starts a shot from, as a search-path asset path
        #: (celtex.nodes sets it).
        self.standard_graph: str | None = None

    def register(self, node_type: type[NodeType], *, origin: str = "") -> None:
        node_type.check_declaration()
        existing = self._types.get(node_type.name)
        if existing is not None and existing is not node_type:
            raise ValueError(
                f"node type {node_type.name!r} from {origin or node_type.__module__} clashes with "
                f"the one from {self._origin[node_type.name]}")
        self._types[node_type.name] = node_type
        self._origin[node_type.name] = origin or node_type.__module__

    def register_upgrade(self, type_name: str, from_version: int, upgrade: Upgrade) -> None:
        """Register ``upgrade``, which rewrites ``type_name``'s opinions written for
        ``from_version`` into those of ``from_version + 1`` (OpenTimelineIO's schema
        upgrades). A version step with no function changes no opinion."""
        _add_upgrade(self._upgrades, "upgrade", type_name, from_version, upgrade)

    def register_output_upgrade(self, type_name: str, from_version: int, upgrade: OutputUpgrade) -> None:
        """Register ``upgrade``, which rewrites a layer's opinion of a ``CeltexOutput`` whose
        source is a ``type_name`` node written for ``from_version`` into what
        ``from_version + 1`` delivers (an output renamed, moved to another node or gone)."""
        _add_upgrade(self._output_upgrades, "output upgrade", type_name, from_version, upgrade)

    def upgrades(self, type_name: str, from_version: int, to_version: int) -> list[Upgrade]:
        """The chain of upgrade functions taking ``type_name`` from one version to another."""
        return [u for v in range(from_version, to_version) if (u := self._upgrades.get((type_name, v)))]

    def output_upgrades(self, type_name: str, from_version: int, to_version: int) -> list[OutputUpgrade]:
        """The chain of output upgrades taking ``type_name``'s outputs from one version to another."""
        return [u for v in range(from_version, to_version) if (u := self._output_upgrades.get((type_name, v)))]

    def add_search_path(self, folder: Path) -> None:
        """Let shots name the USD layers under ``folder`` by search path (``@pkg/layer.usda@``)."""
        folder = Path(folder).resolve()
        if folder not in self.search_paths:
            self.search_paths.append(folder)

    def get(self, name: str) -> type[NodeType] | None:
        return self._types.get(name)

    def origin(self, name: str) -> str:
        return self._origin[name]

    def names(self) -> list[str]:
        return sorted(self._types)

    def types(self) -> list[type[NodeType]]:
        return [self._types[n] for n in self.names()]


def _add_upgrade(table: dict, what: str, type_name: str, from_version: int, upgrade) -> None:
    if not isinstance(from_version, int) or from_version < 1:
        raise ValueError(f"{what} of {type_name!r}: from_version must be a positive int, got {from_version!r}")
    if (type_name, from_version) in table:
        raise ValueError(f"{what} of {type_name!r} from v{from_version} is registered twice")
    table[type_name, from_version] = upgrade


_REGISTRY: Registry | None = None


def registry() -> Registry:
    """The process-wide registry, loaded from entry points and ``CELTEX_NODE_MODULES`` once."""
    global _REGISTRY
    if _REGISTRY is None:
        reg = Registry()
        for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            with _loading(f"plugin {ep.name!r} (entry point {ep.value} in {ENTRY_POINT_GROUP})"):
                ep.load()(reg)
        for module_name in filter(None, (m.strip() for m in os.environ.get(ENV_MODULES, "").split(","))):
            with _loading(f"plugin module {module_name!r} (from ${ENV_MODULES})"):
                module = importlib.import_module(module_name)
                if not callable(getattr(module, "register", None)):
                    raise PluginError(f"plugin module {module_name!r} (from ${ENV_MODULES}) has no register(registry) function")
                module.register(reg)
        _REGISTRY = reg
    return _REGISTRY


@contextmanager
def _loading(what: str):
    """Turns any failure while loading one plugin into a :class:`PluginError` naming it."""
    try:
        yield
    except PluginError:
        raise
    except Exception as exc:
        cause = str(exc) if isinstance(exc, ImportError) else f"{type(exc).__name__}: {exc}"
        raise PluginError(f"cannot load {what}: {cause}") from exc
