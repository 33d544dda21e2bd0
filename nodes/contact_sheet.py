"""Contact sheets: per frame, the drawing | the model with its markers | the warped textured
model | the final frame, side by side, so an artist reviews a shot at a glance.

:class:`ContactRowNode` makes one frame's row (a PNG), scaled by OpenImageIO's filtered
resize; :class:`ContactSheetNode` runs once per shot, after the rows, and stacks the rows of
every frame in the cache top to bottom (:func:`stack_rows`). The sheet is cached like any
entry: keyed by its frames and their rows' keys, it is stacked again only when a row changed
or a frame was added. A row is drawn for every frame, also where the warp (or anything
before the render) failed: the drawing and the uv-image with what markers there are, and the
failure in words where the warped model would be.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.annotate import Label, draw_labels, draw_paragraphs
from celtex.nodes.colour import OCIO_CONFIG
from celtex.nodes.composite import over, preview
from celtex.nodes.imageio import ImageReadError, read_image, resize, write_png8
from celtex.nodes.kinds import BEAUTY, CONTACT_ROW, CONTACT_SHEET, FRAME, INK, MARKERS, UV_IMAGE
from celtex.nodes.markers_layer import model_selectors, read_marker_layer
from celtex.nodes.node_io import read_passes

MODEL_MARKER_COLOUR = (0.9, 0.1, 0.1)
DRAWING_MARKER_COLOUR = (0.1, 0.35, 1.0)
FAILURE_COLOUR = (0.7, 0.05, 0.05)


def draw_polyline(image: np.ndarray, points: np.ndarray, colour, *, width: float = 1.5, closed: bool = False) -> None:
    """Paint an antialiased polyline (N, 2) in image space onto an (H, W, 3) image, in place.

    Each segment is sampled every 0.25 px and every sample paints a disc of ``width`` with a
    one-pixel soft edge; coverage is the maximum over samples, so overlaps do not darken.
    """
    points = np.asarray(points, dtype=np.float64)
    if closed:
        points = np.concatenate([points, points[:1]])
    seg = np.diff(points, axis=0)
    steps = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / 0.25)).astype(int)
    t = np.concatenate([np.arange(n) / n for n in steps])
    start = np.repeat(points[:-1], steps, axis=0)
    samples = np.concatenate([start + t[:, None] * np.repeat(seg, steps, axis=0), points[-1:]])
    H, W = image.shape[:2]
    reach = int(np.ceil(width / 2 + 1))
    offsets = np.arange(-reach, reach + 1)
    cx = np.floor(samples[:, 0]).astype(int)[:, None, None] + offsets[None, None, :]
    cy = np.floor(samples[:, 1]).astype(int)[:, None, None] + offsets[None, :, None]
    dist = np.hypot(cx + 0.5 - samples[:, 0, None, None], cy + 0.5 - samples[:, 1, None, None])
    alpha = np.clip(width / 2 + 0.5 - dist, 0.0, 1.0)
    cx, cy = np.broadcast_arrays(cx, cy)
    inside = (cx >= 0) & (cx < W) & (cy >= 0) & (cy < H) & (alpha > 0)
    if not inside.any():
        return
    cx, cy, alpha = cx[inside], cy[inside], alpha[inside]
    x0, y0 = cx.min(), cy.min()  # only the box the line touches is painted
    coverage = np.zeros((cy.max() - y0 + 1, cx.max() - x0 + 1))
    np.maximum.at(coverage, (cy - y0, cx - x0), alpha)
    box = image[y0:y0 + coverage.shape[0], x0:x0 + coverage.shape[1]]
    box[...] = box * (1 - coverage[..., None]) + np.asarray(colour) * coverage[..., None]


def uv_panel(uv_images: Sequence[dict[str, np.ndarray]]) -> np.ndarray:
    """The uv-images shown as colours (R, G) = (u, v), blue = id, on grey (paper Figure 3b);
    where several layers' uv-images overlap, the nearest (smallest Z) shows."""
    panel = np.full(uv_images[0]["u"].shape + (3,), 0.25)
    nearest = np.full(uv_images[0]["u"].shape, np.inf)
    for passes in uv_images:
        shown = (passes["id"] > 0) & (passes["Z"] < nearest)
        rgb = np.stack([passes["u"] % 1.0, passes["v"] % 1.0, np.minimum(passes["id"] / 4.0, 1.0)], axis=-1)
        panel[shown] = rgb[shown]
        nearest[shown] = passes["Z"][shown]
    return panel


def marker_points(marker) -> np.ndarray:
    """A marker curve sampled densely enough to draw (32 points per control point)."""
    return marker.evaluate(np.linspace(0.0, 1.0, 32 * marker.n_control, endpoint=not marker.closed))


def selector_labels(markers, *, size: int = 11) -> list[Label]:
    """A label per model marker with its selector, anchored along the curve (mid-length first)."""
    labels = []
    for selector, marker in model_selectors(markers):
        xy = marker.evaluate(np.array([0.5, 0.25, 0.75, 0.1, 0.9, 0.0]))
        labels.append(Label(selector, [tuple(p) for p in xy], MODEL_MARKER_COLOUR))
    return labels


def failure_panel(shape: tuple[int, int], failures: Sequence[str]) -> np.ndarray:
    """A light card with the failures written on it, for the panel a failure left empty."""
    panel = np.full(shape + (3,), 0.92)
    draw_paragraphs(panel, [("Not warped:", FAILURE_COLOUR)] + [(text, FAILURE_COLOUR) for text in failures], size=12)
    return panel


def on_grey(rgba_display: np.ndarray) -> np.ndarray:
    """Straight-alpha display RGBA over a light grey card."""
    alpha = rgba_display[..., 3:4]
    return rgba_display[..., :3] * alpha + 0.8 * (1 - alpha)


def contact_row(panels: Sequence[np.ndarray], *, gap: int = 4) -> np.ndarray:
    """Panels (H, W, 3) side by side with a dark gap between them."""
    height = max(p.shape[0] for p in panels)
    spacer = np.full((height, gap, 3), 0.1)
    row = []
    for panel in panels:
        row += [panel, spacer]
    return np.concatenate(row[:-1], axis=1)


def scaled(image: np.ndarray, scale: float) -> np.ndarray:
    """``image`` (H, W, C) resized to ``(round(H scale), round(W scale))`` (at least 1 px), by
    a filtered resize; unchanged at scale 1."""
    if scale == 1.0:
        return image
    height, width = image.shape[:2]
    return resize(image, max(1, round(width * scale)), max(1, round(height * scale)))


def stack_rows(rows: Sequence[np.ndarray]) -> np.ndarray:
    """Rows (H_i, W_i, C_i) top to bottom in the order given; narrower rows (and rows with
    fewer channels) are padded with white."""
    width = max(r.shape[1] for r in rows)
    channels = max(r.shape[2] for r in rows)
    return np.concatenate([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, channels - r.shape[2])), constant_values=1.0)
                           for r in rows], axis=0)


class ContactRowNode(NodeType):
    """One frame's row of a contact sheet, for review."""

    name = "contact_row"
    version = 4  # 2: several layers' uv-images and model markers; 3: a filtered resize to the exact scale;
    # 4: model markers labelled by selector, and a row (with the failure) where the warp failed
    doc = "Drawing | model with model (red) and drawing (blue) markers | warped textured model | final frame."
    inputs = (
        Input("ink", INK, "the drawing's ink matte"),
        Input("uv", UV_IMAGE, "the uv-image of each layer's model", multiple=True),
        Input("model_markers", MARKERS, "the model markers each layer's warp used", multiple=True, fallible=True),
        Input("drawing_markers", MARKERS, "the drawing markers", fallible=True),
        Input("layers", BEAUTY, "the rendered layers", multiple=True, fallible=True),
        Input("frame", FRAME, "the composited frame", fallible=True),
    )
    params = (Param("scale", "float", 1.0, "panel size relative to the shot's resolution", range=(0.1, 1.0)),)
    outputs = (Output("row", CONTACT_ROW, "the row: four panels side by side (schemas/files/contact_row.md)"),)
    environment = (OCIO_CONFIG,)  # the panels are previews through the OCIO display

    def compute(self, ctx) -> None:
        failures = list(dict.fromkeys(text for texts in ctx.failures.values() for text in texts))
        try:
            ink = read_image(ctx.inputs["ink"][0]).pixels
            layers = [read_image(p) for p in ctx.inputs["layers"]]
            frame = read_image(ctx.inputs["frame"][0]).pixels if ctx.inputs["frame"] else None
        except ImageReadError as exc:
            raise BadInput(exc.message, file=str(exc.path)) from None
        drawing = np.repeat(1.0 - ink[..., 3:4], 3, axis=2)  # the ink, black on white
        model = uv_panel([read_passes(path, ("u", "v", "id", "Z"))[0] for path in ctx.inputs["uv"]])
        labels = []
        for path in ctx.inputs["model_markers"]:
            markers = read_marker_layer(path)[0]
            for marker in markers:
                draw_polyline(model, marker_points(marker), MODEL_MARKER_COLOUR, closed=marker.closed)
            labels += selector_labels(markers)
        for path in ctx.inputs["drawing_markers"]:
            for marker in read_marker_layer(path)[0]:
                draw_polyline(model, marker_points(marker), DRAWING_MARKER_COLOUR, closed=marker.closed)
                draw_polyline(drawing, marker_points(marker), DRAWING_MARKER_COLOUR, width=1.0, closed=marker.closed)
        draw_labels(model, labels, size=11)
        if failures or frame is None:
            warped = failure_panel(drawing.shape[:2], failures)
            final = np.full_like(drawing, 0.8)
        else:
            beauty = np.zeros_like(frame)
            for layer in layers:
                beauty = over(np.stack([layer.channel(c) for c in "RGBA"], axis=-1), beauty)
            warped, final = on_grey(preview(beauty)), on_grey(preview(frame))
        row = contact_row([drawing, model, warped, final])
        write_png8(ctx.output("row"), scaled(row, ctx.params["scale"]))


class ContactSheetNode(NodeType):
    """A shot's contact sheet: the rows of its frames, once per shot, after them."""

    name = "contact_sheet"
    version = 1
    per_shot = True
    doc = "Stack the contact rows of every frame in the cache, top to bottom in frame order."
    inputs = (Input("rows", CONTACT_ROW, "each frame's contact row"),)
    outputs = (Output("sheet", CONTACT_SHEET, "the rows top to bottom, frames not rendered yet left out"),)

    def compute(self, ctx) -> None:
        try:
            rows = [read_image(path).pixels for path in ctx.inputs["rows"]]
        except ImageReadError as exc:
            raise BadInput(exc.message, file=str(exc.path)) from None
        write_png8(ctx.output("sheet"), stack_rows(rows))

