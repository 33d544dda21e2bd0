"""celtex.nodes' subcommands of ``celtex``, added through the ``celtex.commands`` entry point
(graph/cli.py): ``celtex markers list|preview`` (:mod:`celtex.nodes.markers_view`).

Kept light: building the parser imports no stage; a command imports what it runs.
"""

from __future__ import annotations

from pathlib import Path


def _lazy(name: str):
    def run(args) -> int:
        from celtex.nodes import markers_view

        return getattr(markers_view, name)(args)

    return run


def add_commands(subparsers) -> None:
    """The ``celtex.commands`` entry point: adds ``celtex markers list|preview``."""
    from celtex.graph.cli import add_shot_arguments

    markers = subparsers.add_parser("markers", help="see a frame's model markers, strokes, traces and pairs")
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
