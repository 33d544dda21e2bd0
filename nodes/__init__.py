"""celtex.nodes — the stages of the paper's process, one module each.

Each module holds the algorithm as plain functions over numpy arrays and, where the engine
runs it, a thin node class adapting files to those functions. :func:`register` is the
``celtex.node_types`` entry point through which the engine finds them.
"""


from pathlib import Path


def register(registry) -> None:
    """Register celtex's own node types with the engine's registry."""
    from celtex.nodes.acquire import AcquireNode
    from celtex.nodes.aovs import AovsNode, StMapNode
    from celtex.nodes.composite import CompositeNode, PreviewNode
    from celtex.nodes.contact_sheet import ContactRowNode, ContactSheetNode
    from celtex.nodes.fit import FitNode
    from celtex.nodes.ghostbust import GhostbustNode
    from celtex.nodes.motion import MotionVectorsNode
    from celtex.nodes.render import RenderNode
    from celtex.nodes.scan import ScanNode
    from celtex.nodes.shade import ShadeNode
    from celtex.nodes.silhouette import SilhouetteNode
    from celtex.nodes.trace import TraceNode
    from celtex.nodes.uv_render import UvRenderNode
    from celtex.nodes.upgrades import register as register_upgrades
    from celtex.nodes.warp import WarpNode

    for node_type in (ScanNode, UvRenderNode, SilhouetteNode, FitNode, GhostbustNode, TraceNode,
                      WarpNode, RenderNode, StMapNode, AovsNode, MotionVectorsNode, ShadeNode, AcquireNode, CompositeNode, PreviewNode, ContactRowNode, ContactSheetNode):
        registry.register(node_type)
    register_upgrades(registry)  # shots written for older versions of these types
    # layers/ is a USD search path: shots sublayer @celtex/standard_graph.usda@, found
    # wherever celtex is installed
    registry.add_search_path(Path(__file__).resolve().parent / "layers")
    registry.standard_graph = "celtex/standard_graph.usda"

