"""See a frame's markers before pairing: ``celtex markers list`` and ``celtex markers preview``.

Pairing (paper §3 d–e) needs the model markers' names: the selectors the warp resolves
(``silhouette:0``, ``border:u0:1``; :func:`~celtex.nodes.markers_layer.model_selectors`).
:func:`frame_view` gathers, for one frame, what each warp of the shot would pair — its model
markers with their selectors, the artist's strokes, their traces and fitted drawing
markers, the marker pairs and whether each resolves, asked of the warp's own
:func:`~celtex.nodes.warp_pairs.frame_markers` — evaluating the stages it needs through the engine
(:func:`celtex.graph.evaluate.pull`: cached as in a render), never the warp itself, so it works
on a shot with no pairs yet. :func:`list_text` says it in words, :func:`preview_image` draws
it on the scan. :func:`cmd_list` and :func:`cmd_preview` are ``celtex markers list|preview``
(added to ``celtex`` by :mod:`celtex.nodes.commands`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from celtex.graph.errors import BadInput
from celtex.nodes.annotate import Label, draw_labels, draw_paragraphs, paragraphs_height
from celtex.nodes.contact_sheet import DRAWING_MARKER_COLOUR, MODEL_MARKER_COLOUR, draw_polyline, marker_points
from celtex.nodes.curves import MarkerCurve
from celtex.nodes.imageio import read_image, write_png8
from celtex.nodes.markers_layer import (
    AUTO, CARRIED, HAND, PairSpec, border_aliases, frame_origin, model_selectors, read_marker_layer, read_pairs,
    read_strokes, read_traces, read_unsnapped_segments,
)
from celtex.nodes.node_io import open_layer_stage, shot_camera, shot_mesh
from celtex.nodes.trace import TraceNode
from celtex.nodes.warp import WarpNode
from celtex.nodes.warp_equations import Marker, MarkerPairSamples
from celtex.nodes.warp_pairs import frame_markers

STROKE_COLOUR = (0.45, 0.75, 1.0)
UNSNAPPED_COLOUR = (1.0, 0.55, 0.0)
PAIR_COLOUR = (0.05, 0.6, 0.15)
PROBLEM_COLOUR = (0.75, 0.2, 0.0)


@dataclass
class PairView:
    """A marker pair of the frame: resolved into the warp's samples, or why not."""

    spec: PairSpec
    marker: Marker | None = None
    problem: str | None = None


@dataclass
class LayerView:
    """What one warp node pairs on the frame."""

    warp: str
    name: str  # the label prefix when the shot has several warps ("" when one)
    pairs_scope: str
    model_node: str
    markers: list[tuple[str, MarkerCurve]] = field(default_factory=list)  # (selector, marker)
    aliases: list[tuple[str, MarkerCurve]] = field(default_factory=list)  # border names silhouettes answer to
    pairs: list[PairView] = field(default_factory=list)
    problem: str | None = None  # the pairs could not be read at all


@dataclass
class FrameView:
    """A frame's markers: every warp's, and the strokes they share."""

    shot: Path
    frame: int
    resolution: tuple[int, int]
    ink: np.ndarray | None                        # (H, W) ink coverage of the scan
    strokes: dict[str, tuple[np.ndarray, bool]]   # the artist's, as drawn
    strokes_scope: str | None
    traces: dict[str, tuple[np.ndarray, bool]]    # snapped onto the ink
    unsnapped: dict[str, tuple[int, ...]]
    drawing: dict[str, MarkerCurve]               # fitted drawing markers by stroke name
    layers: list[LayerView]
    messages: list = field(default_factory=list)  # (node, frame, Message) of the stages evaluated
    made: dict[str, str] = field(default_factory=dict)  # per stroke, who made its points on the frame


def _upstream_of_type(shot, start: str, type_name: str) -> str | None:
    """The first node of type ``type_name`` upstream of ``start`` (itself included), breadth first."""
    queue, seen = [start], set()
    while queue:
        path = queue.pop(0)
        if path in seen:
            continue
        seen.add(path)
        if shot.nodes[path].type.name == type_name:
            return path
        queue += shot.nodes[path].upstream()
    return None


def _wire(shot, node: str, name: str) -> str | None:
    wires = shot.nodes[node].wires.get(name, [])
    return wires[0].node if wires else None


def warp_nodes(shot, only: str | None = None) -> list[str]:
    """The shot's warp nodes (or the one named ``only``), in graph order; a BadInput if none."""
    warps = [p for p, n in shot.nodes.items() if n.type.name == WarpNode.name]
    if only is not None:
        if only not in warps:
            raise BadInput(f"--warp {only}: not a warp node of the shot (warp nodes: {', '.join(warps) or 'none'})")
        return [only]
    if not warps:
        raise BadInput(f"the shot {shot.path} has no warp node: nothing pairs markers there")
    return warps


def frame_view(shot, cache, frame: int, *, warp: str | None = None) -> FrameView:
    """Evaluate what the warps of ``frame`` read (not the warps) and gather their markers."""
    from celtex.graph.evaluate import pull

    warps = warp_nodes(shot, warp)
    model_nodes = {w: _wire(shot, w, "model_markers") for w in warps}
    drawing_nodes = {w: _wire(shot, w, "drawing_markers") for w in warps}
    trace_nodes = list(dict.fromkeys(t for d in drawing_nodes.values() if d
                                     if (t := _upstream_of_type(shot, d, TraceNode.name))))
    ink_node = _wire(shot, trace_nodes[0], "ink") if trace_nodes else None
    wanted = [n for n in [*model_nodes.values(), *drawing_nodes.values(), *trace_nodes, ink_node] if n]
    entries, outcomes = pull(shot, frame, cache, list(dict.fromkeys(wanted)))

    ink = read_image(entries[ink_node].files["ink"]).channel("A") if ink_node else None
    strokes, scopes, traces, unsnapped = {}, [], {}, {}
    for trace_node in trace_nodes:
        node = shot.nodes[trace_node]
        scopes.append(shot.param_value(node, node.type.param("strokes"), frame))
        strokes.update(read_strokes(shot.stage, scopes[-1], frame))
        stage = open_layer_stage(entries[trace_node].files["traces"])
        traces.update(read_traces(stage))
        unsnapped.update(read_unsnapped_segments(stage))
    drawing_of = {d: {m.label: m for m in read_marker_layer(entries[d].files["markers"])[0]}
                  for d in dict.fromkeys(drawing_nodes.values()) if d}

    layers = []
    for w in warps:
        node = shot.nodes[w]
        params = {p.name: shot.param_value(node, p, frame) for p in node.type.params}
        markers, periodic = read_marker_layer(entries[model_nodes[w]].files["markers"])
        name = w.rsplit("/", 2)[-2] if len(warps) > 1 else ""
        layer = LayerView(w, name, params["pairs"], model_nodes[w], model_selectors(markers),
                          border_aliases(markers, periodic=periodic))
        try:
            specs = read_pairs(shot.stage, params["pairs"], frame)
            at_frame = SimpleNamespace(stage=lambda: shot.stage, frame=frame, resolution=shot.resolution)
            mesh, camera = shot_mesh(at_frame, params["model"]), shot_camera(at_frame, params["camera"])
        except BadInput as exc:
            layer.problem = str(exc)
            specs = []
        for spec in specs:
            try:
                (marker,) = frame_markers(shot.stage, [spec], params["pairs"], frame, model_markers=markers,
                                          drawing_markers=drawing_of.get(drawing_nodes[w], {}), mesh=mesh, camera=camera,
                                          samples=params["samples"], periodic=periodic)
                layer.pairs.append(PairView(spec, marker))
            except BadInput as exc:
                layer.pairs.append(PairView(spec, problem=str(exc)))
        if not specs and layer.problem is None:
            layer.problem = f"no marker pairs under {params['pairs']}: the warp cannot run on this frame"
        layers.append(layer)
    messages = [(o.node, o.frame, m) for o in outcomes for m in o.messages]
    drawing = {name: m for markers in drawing_of.values() for name, m in markers.items()}
    made = {}
    for scope in scopes:
        for name in read_strokes(shot.stage, scope, frame):
            origin, key = frame_origin(shot.stage.GetPrimAtPath(f"{scope}/{name}"), frame)
            made[name] = {HAND: "by hand", AUTO: "by auto", CARRIED: f"carried from frame {key}"}[origin]
    return FrameView(shot.path, frame, shot.resolution, ink, strokes, ", ".join(scopes) or None, traces, unsnapped,
                     drawing, layers, messages, made)


# ------------------------------------------------------------------------------- words

def _kind(label: str) -> str:
    return f"border {label[-2]} = {label[-1]}" if label.startswith("border:") else label


def _length(xy: np.ndarray, closed: bool) -> float:
    pts = np.concatenate([xy, xy[:1]]) if closed and len(xy) > 1 else xy
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def _box(xy: np.ndarray) -> str:
    (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
    return f"({x0:.1f}, {y0:.1f})-({x1:.1f}, {y1:.1f})"


def list_text(view: FrameView) -> str:
    """The frame's model markers, strokes and pairs, in words (``celtex markers list``)."""
    from celtex.graph.messages import format_message

    width, height = view.resolution
    out = [f"shot {view.shot}, frame {view.frame} ({width}x{height} px)"]
    for layer in view.layers:
        out.append(f"\nwarp {layer.warp}: model markers from {layer.model_node}, pairs under {layer.pairs_scope}")
        if layer.markers:
            out.append(f"  {'selector':<16} {'kind':<14} {'shape':<7} {'length px':>9}  bounding box (x0, y0)-(x1, y1)")
        for selector, marker in layer.markers:
            also = [alias for alias, m in layer.aliases if m is marker]
            out.append(f"  {selector:<16} {_kind(marker.label):<14} {'closed' if marker.closed else 'open':<7} "
                       f"{marker.length():>9.1f}  {_box(marker_points(marker))}"
                       + (f"  also {', '.join(also)} (a border seen edge-on)" if also else ""))
        if not layer.markers:
            out.append("  no model markers on this frame")
        for pair in layer.pairs:
            spec = pair.spec
            verdict = "resolves" if pair.problem is None else f"does not resolve: {pair.problem}"
            out.append(f"  pair {spec.name!r}: {spec.model} <-> stroke {spec.drawing!r} "
                       f"(weight {spec.weight:g}) {verdict}")
        if layer.problem:
            out.append(f"  {layer.problem}")
    if view.strokes_scope is not None:
        out.append(f"\nstrokes under {view.strokes_scope}:")
        if view.strokes:
            out.append(f"  {'name':<16} {'shape':<7} {'points':>6} {'length px':>9}  bounding box (x0, y0)-(x1, y1)  trace")
        for name, (xy, closed) in view.strokes.items():
            missing = view.unsnapped.get(name, ())
            trace = "found no ink on segments " + str(list(missing)) if missing else "on the ink"
            if name in view.drawing:
                trace += f", fitted with {view.drawing[name].n_control} control points"
            if name in view.made:
                trace += f"; {view.made[name]}"
            out.append(f"  {name:<16} {'closed' if closed else 'open':<7} {len(xy):>6} {_length(xy, closed):>9.1f}  "
                       f"{_box(xy):<30} {trace}")
        if not view.strokes:
            out.append("  no strokes on this frame")
    for node, frame, message in view.messages:
        out.append(format_message(node, frame, message))
    return "\n".join(out)


# ------------------------------------------------------------------------------ picture

def _pair_lines(marker: Marker) -> list[np.ndarray]:
    """Segments joining corresponding points of a pair's two halves (model -> drawing)."""
    if isinstance(marker, MarkerPairSamples):
        n = len(marker.model_xy)
        ks = [n // 2] if not marker.closed else [0, n // 4, n // 2, 3 * n // 4]
        return [np.stack([marker.model_xy[k], marker.drawing_xy[k]]) for k in ks]
    return [np.stack([marker.model_xy, marker.drawing_xy])]


def _anchors(xy: np.ndarray) -> list[tuple[float, float]]:
    """Places along a polyline to try a label at: the middle first, then ever nearer the ends."""
    order = [0.5, 0.3, 0.7, 0.15, 0.85, 0.4, 0.6, 0.05, 0.95]
    return [tuple(xy[int(round(f * (len(xy) - 1)))]) for f in order]


def preview_image(view: FrameView, *, size: int = 13) -> np.ndarray:
    """The scan (grey ink on white) with the strokes (light blue; orange where no ink was
    found), traces (blue), model markers (red, labelled by selector), pairs (green lines
    between corresponding points of their two halves, labelled) and, in a strip below,
    what does not resolve. (H + strip, W, 3) display values in [0, 1]; the scan keeps its
    pixel coordinates."""
    width, height = view.resolution
    image = np.ones((height, width, 3))
    if view.ink is not None:
        image -= 0.6 * np.clip(view.ink, 0.0, 1.0)[..., None]
    labels = []
    for name, (xy, closed) in view.strokes.items():
        if len(xy) > 1:
            draw_polyline(image, xy, STROKE_COLOUR, width=1.0, closed=closed)
    paired = {p.spec.drawing for layer in view.layers for p in layer.pairs if p.marker is not None}
    for name, (xy, closed) in view.traces.items():
        if len(xy) > 1:
            draw_polyline(image, xy, DRAWING_MARKER_COLOUR, width=1.0, closed=closed)
        if name not in paired:  # a paired stroke is named by its pair's label
            labels.append(Label(name, _anchors(xy), DRAWING_MARKER_COLOUR))
    for layer in view.layers:
        prefix = f"{layer.name} " if layer.name else ""
        for selector, marker in layer.markers:
            draw_polyline(image, marker_points(marker), MODEL_MARKER_COLOUR, width=1.5, closed=marker.closed)
            also = "".join(f" = {alias}" for alias, m in layer.aliases if m is marker)
            labels.append(Label(prefix + selector + also, _anchors(marker_points(marker)), MODEL_MARKER_COLOUR))
        for pair in layer.pairs:
            if pair.marker is None:
                continue
            if isinstance(pair.marker, MarkerPairSamples) and pair.spec.model.startswith("st:"):
                draw_polyline(image, pair.marker.model_xy, MODEL_MARKER_COLOUR, width=1.5, closed=pair.marker.closed)
            lines = _pair_lines(pair.marker)
            for segment in lines:
                draw_polyline(image, segment, PAIR_COLOUR, width=1.0)
            labels.append(Label(f"{prefix}{pair.spec.name}", [tuple(s[1]) for s in lines] + _anchors(
                pair.marker.drawing_xy if isinstance(pair.marker, MarkerPairSamples) else lines[0]), PAIR_COLOUR))
    draw_labels(image, labels, size=size)
    for name, (xy, closed) in view.strokes.items():  # over the labels: what the artist must fix
        loop = np.concatenate([xy, xy[:1]]) if closed else xy
        for i in view.unsnapped.get(name, ()):
            if i + 1 < len(loop):
                draw_polyline(image, loop[i:i + 2], UNSNAPPED_COLOUR, width=2.5)

    problems = [f"{layer.name + ' ' if layer.name else ''}pair {p.spec.name!r}: {p.problem}"
                for layer in view.layers for p in layer.pairs if p.problem]
    problems += [f"{layer.warp}: {layer.problem}" for layer in view.layers if layer.problem]
    problems += [f"stroke {name!r}: segments {list(s)} found no ink (orange); kept as drawn"
                 for name, s in view.unsnapped.items() if s]
    key = f"frame {view.frame}: model markers red (by selector), strokes light blue, traces blue, pairs green"
    strip = np.full((paragraphs_height([key, *problems], width, size=size), width, 3), 0.95)
    draw_paragraphs(strip, [(key, (0.2, 0.2, 0.2))] + [(p, PROBLEM_COLOUR) for p in problems], size=size)
    return np.concatenate([image, strip], axis=0)


# ---------------------------------------------------------------------------- commands

def _frame_view(args) -> FrameView:
    from celtex.graph.cache import Cache
    from celtex.graph.frames import select_frames
    from celtex.graph.shot import load_shot

    shot = load_shot(args.shot, cache_dir=args.cache, node_checks=False)  # a shot with no pairs yet is fine
    frame = select_frames(str(args.frame) if args.frame is not None else None, shot.frames[0], shot.frames[-1])[0]
    return frame_view(shot, Cache(shot.cache_dir), frame, warp=args.warp)


def cmd_list(args) -> int:
    try:
        print(list_text(_frame_view(args)))
    except BadInput as exc:
        print(f"celtex markers: {exc}", file=sys.stderr)
        return 2
    return 0


def cmd_preview(args) -> int:
    try:
        view = _frame_view(args)
    except BadInput as exc:
        print(f"celtex markers: {exc}", file=sys.stderr)
        return 2
    write_png8(args.output, preview_image(view))
    print(f"wrote {args.output}: frame {view.frame}, " + "; ".join(
        f"{layer.warp}: {len(layer.markers)} model markers, {sum(p.problem is None for p in layer.pairs)} of "
        f"{len(layer.pairs)} pairs resolve" for layer in view.layers))
    return 0
