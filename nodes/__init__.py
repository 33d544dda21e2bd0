"""celtex.nodes — the stages of the paper's process, one module each.

Each module holds the algorithm as plain functions over numpy arrays and, where the engine
runs it, a thin node class adapting files to those functions. :func:`register` is the
``celtex.node_types`` entry point through which the engine finds them.
"""


from pathlib import Path


def register(registry) -> None:
    """Register celtex's own node types with the engine's registry."""
    from celtex.nodes.composite import CompositeNode
    from celtex.nodes.contact_sheet import ContactRowNode
    from celtex.nodes.fit import FitNode
    from celtex.nodes.ghostbust import GhostbustNode
    from celtex.nodes.render import RenderNode
    from celtex.nodes.scan import ScanNode
    from celtex.nodes.silhouette import SilhouetteNode
    from celtex.nodes.trace import TraceNode
    from celtex.nodes.uv_render import UvRenderNode
    from celtex.nodes.warp import WarpNode

    for node_type in (ScanNode, UvRenderNode, SilhouetteNode, FitNode, GhostbustNode, TraceNode,
                      WarpNode, RenderNode, CompositeNode, ContactRowNode):
        registry.register(node_type)
    registry.register_upgrade("warp", 1, _warp_v1_keeps_the_paper_form)
    # layers/ is a USD search path: shots sublayer @celtex/standard_graph.usda@, found
    # wherever celtex is installed
    registry.add_search_path(Path(__file__).resolve().parent / "layers")
    registry.standard_graph = "celtex/standard_graph.usda"


def _warp_v1_keeps_the_paper_form(spec) -> None:
    """warp v1 -> v2: v2 is exact at the markers by default (``inputs:exact``, nodes/warp_exact.py);
    an opinion written for v1 says ``exact = false`` where it says nothing, so a shot renders
    as it did until its author turns the correction on."""
    from pxr import Sdf

    if "inputs:exact" not in spec.properties:
        Sdf.AttributeSpec(spec, "inputs:exact", Sdf.ValueTypeNames.Bool).default = False
