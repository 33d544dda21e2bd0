"""celtex.nodes' subcommands of ``celtex``, added through the ``celtex.commands`` entry point
(graph/cli.py): ``celtex markers list|preview`` (:mod:`celtex.nodes.markers_view`),
``celtex markers auto`` (:mod:`celtex.nodes.markers_auto`), ``celtex markers carry``
(:mod:`celtex.nodes.markers_carry`), ``celtex export`` (:mod:`celtex.nodes.export`) and
``celtex acquire`` (:mod:`celtex.nodes.acquire`).

Kept light: building the parser imports no stage; a command imports what it runs.
"""

from __future__ import annotations

from pathlib import Path


def _lazy(name: str, module: str = "markers_view"):
    def run(args) -> int:
        import importlib

        return getattr(importlib.import_module(f"celtex.nodes.{module}"), name)(args)

    return run


def add_commands(subparsers) -> None:
    """The ``celtex.commands`` entry point: adds ``celtex markers list|preview|auto|carry``, ``celtex export`` and
    ``celtex acquire``."""
    from celtex.graph.cli import add_shot_arguments

    markers = subparsers.add_parser("markers", help="see a frame's model markers, strokes, traces and pairs; "
                                                    "guess strokes and pairs from the model; carry a key frame's to the others")
    sub = markers.add_subparsers(dest="markers_command", required=True)
    for name, help_text, func in (
            ("list", "print the frame's model markers (selector, kind, shape, length, box), strokes and pairs", "cmd_list"),
            ("preview", "draw the frame's markers, labelled, on its scan", "cmd_preview")):
        p = add_shot_arguments(sub.add_parser(name, help=help_text))
        p.add_argument("--frame", type=int, help="the frame (default: the shot's first)")
        p.add_argument("--warp", metavar="NODE", help="only this warp node's markers (default: every warp's)")
        if name == "preview":
            p.add_argument("-o", "--output", type=Path, required=True, help="the PNG to write")
        p.set_defaults(func=_lazy(func))
    p = add_shot_arguments(sub.add_parser(
        "auto", help="guess strokes and pairs: each chosen model marker's curve snapped onto the ink (origin auto)",
        description="For each frame and each chosen model marker, its own image curve is the rough stroke: it is "
                    "snapped onto the frame's ink (the trace stage), the stretch where ink was found is kept and "
                    "written to the markers layer as a stroke and a pair with celtex:origin = \"auto\", "
                    "celtex:confidence (share of the curve on ink) and celtex:meanShift (px). Strokes and pairs a "
                    "person authored are never overwritten unless --replace. The file is saved atomically, the "
                    "previous one kept as markers.usda.bak."))
    p.add_argument("--frames", help="frames, e.g. 1-12 or 1,3,5-8 (default: all)")
    p.add_argument("--select", help="model marker selectors, comma separated (default: silhouette:0), "
                                    "e.g. silhouette:0,border:u0")
    p.add_argument("--replace", action="store_true",
                   help="replace hand-authored pairs of the same model marker (switched off on those frames)")
    p.add_argument("--min-found", type=float, default=0.5,
                   help="skip a pair whose curve found ink along less than this share of it (default 0.5)")
    p.add_argument("--warp", metavar="NODE", help="only this warp node's markers (default: every warp's)")
    p.set_defaults(func=_lazy("cmd_auto", "markers_auto"))
    p = add_shot_arguments(sub.add_parser(
        "carry", help="carry a key frame's strokes and pairs to other frames by the model markers' motion",
        description="Each stroke of key frame K that a pair names with a model marker is moved to each frame of "
                    "--to by that marker's motion (the marker found again on the frame by where it lies on the "
                    "surface; each stroke point keeps its offset from the marker's curve), snapped onto the "
                    "frame's ink (the trace stage) and written into the same stroke with "
                    "celtex:carriedFrom = K; its pair is switched on there and names the frame's marker. A frame "
                    "whose points a person drew, or edited since a tool wrote them, is a key and is never "
                    "overwritten unless --replace. The file is saved atomically, the previous one kept as "
                    "markers.usda.bak."))
    p.add_argument("--from", dest="key", type=int, required=True, metavar="K", help="the key frame to carry from")
    p.add_argument("--to", help="frames to carry to, e.g. 2-12 or 2,3,5-8 (default: all but K)")
    p.add_argument("--replace", action="store_true", help="overwrite strokes drawn or edited by hand on those frames")
    p.add_argument("--min-found", type=float, default=0.5,
                   help="leave a frame out where the carried stroke found ink along less than this share (default 0.5)")
    p.add_argument("--warp", metavar="NODE", help="only this warp node's markers (default: every warp's)")
    p.set_defaults(func=_lazy("cmd_carry", "markers_carry"))
    p = add_shot_arguments(subparsers.add_parser(
        "export", help="write the warped model over the frames, with the shot camera, as one animated USD (§9.2)",
        description="The warped model of each warp node (or --warp NODE) over the frames, its topology and st from "
                    "the shot and its points time-sampled in world space, and the shot camera, in one self-contained "
                    "USD layer that opens in usdview. The frames come through the cache as a render has them. It is "
                    "meant to be seen from the shot camera: the warp moves each vertex along its camera ray."))
    p.add_argument("--frames", help="frames, e.g. 1-12 or 1,3,5-8 (default: all)")
    p.add_argument("--warp", metavar="NODE", help="only this warp node's model (default: every warp's)")
    p.add_argument("-o", "--output", type=Path, required=True, help="the USD layer to write (.usda, .usdc or .usd)")
    p.set_defaults(func=_lazy("cmd_export", "export"))
    p = add_shot_arguments(subparsers.add_parser(
        "acquire", help="the texture map the shot's acquire node reads from its photograph (§9.3)",
        description="Texture acquisition, the warp in reverse: the model warped onto markers drawn on a photograph "
                    "says where the photograph sees each texel; the shot's acquire node (schemas/files/acquire.md) "
                    "reads it back into a texture map, transparent where the photograph does not see the surface."))
    p.add_argument("--frame", type=int, help="the frame (default: the shot's first)")
    p.add_argument("-o", "--output", type=Path, required=True, help="the texture EXR to write")
    p.set_defaults(func=_lazy("cmd_acquire", "acquire"))
