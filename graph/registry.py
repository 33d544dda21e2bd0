"""The node-type registry: filled by ``celtex.nodes`` and by third-party plugins.

The engine never imports a concrete node. Node types arrive through the entry-point group
``celtex.node_types`` (celtex's own stages are one entry there, a studio's package another),
each entry a callable that receives the :class:`Registry` and registers its types. For quick
studio tools and tests, ``CELTEX_NODE_MODULES`` may also name modules (comma-separated)
whose ``register(registry)`` function is called.
"""

from __future__ import annotations

import importlib
import os
from importlib.metadata import entry_points
from pathlib import Path

from .declare import NodeType

ENTRY_POINT_GROUP = "celtex.node_types"
ENV_MODULES = "CELTEX_NODE_MODULES"


class Registry:
    """Node types by name."""

    def __init__(self) -> None:
        self._types: dict[str, type[NodeType]] = {}
        self._origin: dict[str, str] = {}
        #: The graph layer ``celtex new`` starts a shot from (celtex.nodes sets it).
        self.standard_graph: Path | None = None

    def register(self, node_type: type[NodeType], *, origin: str = "") -> None:
        node_type.check_declaration()
        existing = self._types.get(node_type.name)
        if existing is not None and existing is not node_type:
            raise ValueError(
                f"node type {node_type.name!r} from {origin or node_type.__module__} clashes with "
                f"the one from {self._origin[node_type.name]}")
        self._types[node_type.name] = node_type
        self._origin[node_type.name] = origin or node_type.__module__

    def get(self, name: str) -> type[NodeType] | None:
        return self._types.get(name)

    def origin(self, name: str) -> str:
        return self._origin[name]

    def names(self) -> list[str]:
        return sorted(self._types)

    def types(self) -> list[type[NodeType]]:
        return [self._types[n] for n in self.names()]


_REGISTRY: Registry | None = None


def registry() -> Registry:
    """The process-wide registry, loaded from entry points and ``CELTEX_NODE_MODULES`` once."""
    global _REGISTRY
    if _REGISTRY is None:
        reg = Registry()
        for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            ep.load()(reg)
        for module_name in filter(None, (m.strip() for m in os.environ.get(ENV_MODULES, "").split(","))):
            importlib.import_module(module_name).register(reg)
        _REGISTRY = reg
    return _REGISTRY
