"""What every file celtex writes says about itself: its format version and the node that made it.

Every node output carries three entries (USD ``customLayerData`` for a layer, header
attributes for an EXR or PNG), so a file found on disk, in a delivery or in the cache says
which layout it follows and which code wrote it — the way OpenTimelineIO names a versioned
schema in every object it serializes:

``celtex:format``
    :data:`FORMAT`, the version of celtex's file layouts (``schemas/files/*.md``). It is
    raised when a layout changes in a way a reader must know about.
``celtex:nodeType``, ``celtex:nodeVersion``
    the node type that wrote the file and its declared version.

The engine sets them around each compute (:func:`writing_outputs`); the writers every node
goes through (``celtex.nodes.imageio`` for images, ``celtex.nodes.node_io.save_layer`` for
USD layers) read them with :func:`output_metadata`, so no node can forget them.

:func:`stamp_layer` also gives a layer what USD's own validators (``pxr.UsdValidation``)
require of any layer opened as a stage: a ``defaultPrim``, ``upAxis`` and ``metersPerUnit``.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar

#: The version of celtex's file layouts (schemas/files/*.md).
FORMAT = 1
FORMAT_KEY, NODE_TYPE_KEY, NODE_VERSION_KEY = "celtex:format", "celtex:nodeType", "celtex:nodeVersion"

#: USD's own fallbacks (UsdGeom), written out on the layers celtex makes that hold no scene of
#: their own (node outputs: image-space curves, an over of the model's points). Stating them
#: changes nothing any USD tool reads from these layers: stage metadata counts only on a
#: stage's root layer, which for a shot is the shot layer.
FALLBACK_UP_AXIS, FALLBACK_METERS_PER_UNIT = "Y", 0.01

_writing: ContextVar[Mapping[str, int | str]] = ContextVar("celtex_output_metadata", default={})


@contextmanager
def writing_outputs(node_type: str, version: int) -> Iterator[None]:
    """Within this block, files written through celtex's writers say ``node_type`` made them."""
    token = _writing.set({FORMAT_KEY: FORMAT, NODE_TYPE_KEY: node_type, NODE_VERSION_KEY: int(version)})
    try:
        yield
    finally:
        _writing.reset(token)


def output_metadata() -> dict[str, int | str]:
    """The entries of the node output being written; empty outside a node's compute."""
    return dict(_writing.get())


def stamp_layer(layer, default_prim: str, *, up_axis: str = FALLBACK_UP_AXIS,
                meters_per_unit: float = FALLBACK_METERS_PER_UNIT) -> None:
    """Give an ``Sdf.Layer`` its ``defaultPrim`` (a root prim's name), ``upAxis``,
    ``metersPerUnit`` and, when a node is writing it, :func:`output_metadata` in its
    ``customLayerData``."""
    layer.defaultPrim = default_prim
    layer.pseudoRoot.SetInfo("upAxis", up_axis)
    layer.pseudoRoot.SetInfo("metersPerUnit", float(meters_per_unit))
    entries = output_metadata()
    if entries:
        data = dict(layer.customLayerData)
        data.update(entries)
        layer.customLayerData = data
