"""celtex.nodes — the stages of the paper's process, one module each.

Each module holds the algorithm as plain functions over numpy arrays and, where the engine
runs it, a thin node class adapting files to those functions. :func:`register` is the
``celtex.node_types`` entry point through which the engine finds them.
"""


def register(registry) -> None:
    """Register celtex's own node types with the engine's registry."""
    for node_type in ():
        registry.register(node_type)
