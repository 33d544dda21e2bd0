"""Compositing a frame: plate, rendered layers, then the line art on top (paper §3f, §7).

The paper composites "the rendered model with the hand-drawn line art and background
scenery" (§3, step f), and renders a character in several layers that "share the same
hand-drawn art" (§7, the fish's body, fins and eyes); semi-transparent parts come from a
hand-painted matte in the texture. Here every image is premultiplied scene-linear ACEScg RGBA
(DESIGN.md, "Conventions"), and a frame is, bottom to top:

1. the background plate (opaque where it has no alpha);
2. the rendered layers, ordered per pixel by depth where they overlap (the nearer wins), or
   in list order (later over earlier) when they carry no depth;
3. the ink matte of the drawing (:func:`celtex.nodes.scan.ink_matte`), over everything.

With ``flat_colour`` the layers are painted in flat colour instead of their texture: the
traditional ink-and-paint frame the paper compares against (Figure 1a beside 1b).

The shaded mode (``shade``, paper §9.1: "it is easy to incorporate many traditional computer
graphics effects such as highlights, shadows") lights each layer with the passes of a shade
node (``celtex.nodes.shade``) before the layers are stacked and the ink goes on top, in
scene-linear: the layer's premultiplied colour times (``ambient`` + the diffuse pass), the
shadow being in that pass, plus, with ``diffuse+specular``, the highlight pass times the
layer's alpha (:func:`shade_layer`). Alpha is kept. ``none`` composites as before.

The 8-bit preview is a node of its own (:class:`PreviewNode`, after the composite), not a
second output of the composite. A node's cache key covers everything its compute reads, so
a display or view on the composite would re-key the scene-linear frame, and with it the
contact row and every deliverable downstream, though not one of their pixels changes. Keys
per output (as Gaffer hashes per plug) would need each output to declare which parameters it
reads — the hand-kept "affects" list the engine contract rules out, unchecked against what
compute reads — and a compute that can make one output without the other, where this one
writes both from one composite. As its own node the preview's key is the frame's key, the
display and the view, and nothing in the engine changes; it previews any premultiplied
scene-linear image (a rendered layer too), as a viewer or a Write node's colourspace would.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.colour import DEFAULT_DISPLAY, DEFAULT_VIEW, OCIO_CONFIG, ColourError, to_display, to_scene_linear
from celtex.nodes.imageio import ImageReadError, read_image, write_exr, write_png8
from celtex.nodes.kinds import BEAUTY, FRAME, INK, PREVIEW, SHADING

__all__ = ["SHADE_MODES", "CompositeNode", "PreviewNode", "composite_frame", "over", "preview", "shade_layer"]

#: How the composite lights its layers: not at all, by the diffuse pass (its shadow in it), or
#: by the diffuse pass and the highlight.
SHADE_MODES = ("none", "diffuse", "diffuse+specular")


def over(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Porter-Duff ``a`` over ``b`` for premultiplied RGBA ``(..., 4)``.

    ``C = Ca + (1 − αa) Cb`` for the colour and the alpha alike.
    """
    a, b = np.asarray(a, dtype=np.float32), np.asarray(b, dtype=np.float32)
    if a.shape[-1:] != (4,) or b.shape[-1:] != (4,):
        raise ValueError(f"over needs premultiplied RGBA (..., 4) images, got shapes {a.shape} and {b.shape}")
    return a + (1.0 - a[..., 3:4]) * b


def shade_layer(rgba: np.ndarray, diffuse: np.ndarray, specular: np.ndarray | None = None, *,
                ambient: float = 0.2) -> np.ndarray:
    """A premultiplied ``(H, W, 4)`` layer lit by its shading passes (§9.1), in scene-linear.

    ``C' = C (ambient + diffuse) + specular α``, alpha kept: ``diffuse`` and ``specular`` are
    ``(H, W, 3)`` light (a shade node's ``diffuse.*`` and ``specular.*``, the light's colour and
    the shadow in them, straight); ``ambient`` is the share of the colour kept where no light
    reaches; ``specular`` None adds no highlight.
    """
    rgba = np.asarray(rgba, dtype=np.float32)
    for name, light in (("diffuse", diffuse), ("specular", specular)):
        if light is not None and np.shape(light) != rgba.shape[:2] + (3,):
            raise ValueError(f"the {name} pass must be {rgba.shape[:2] + (3,)} like its layer, got {np.shape(light)}")
    lit = rgba.copy()
    lit[..., :3] *= np.float32(ambient) + np.asarray(diffuse, dtype=np.float32)
    if specular is not None:
        lit[..., :3] += np.asarray(specular, dtype=np.float32) * rgba[..., 3:4]
    return lit


def _checked_rgba(name: str, pixels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.shape != shape + (4,):
        raise ValueError(f"{name} must be premultiplied RGBA of shape {shape + (4,)}, got {pixels.shape}")
    return pixels


def composite_frame(
    plate: np.ndarray | None,
    layers: Sequence[tuple[np.ndarray, np.ndarray | None]],
    ink: np.ndarray,
    *,
    flat_colour: Sequence[float] | np.ndarray | None = None,
    shading: Sequence[tuple[np.ndarray, np.ndarray | None]] | None = None,
    ambient: float = 0.2,
) -> np.ndarray:
    """Composite one frame: plate, then the rendered layers, then the ink over everything.

    Parameters
    ----------
    plate
        The background, ``(H, W, 3)`` (opaque) or premultiplied ``(H, W, 4)``, scene-linear;
        None for a transparent background.
    layers
        ``(rgba, depth)`` pairs: premultiplied ``(H, W, 4)`` renders and their ``(H, W)``
        camera-space depth (positive in front of the camera), or None. Either every layer has
        a depth, and where layers overlap the nearer is on top, or none has, and later layers
        go over earlier ones. Depth is only read where the layer's alpha is above 0.
    ink
        The drawing's premultiplied ``(H, W, 4)`` ink matte.
    flat_colour
        A scene-linear RGB colour, or one per layer ``(L, 3)``: each layer's RGB becomes the
        colour times its alpha (flat ink-and-paint, for before/after comparisons).
    shading
        ``(diffuse, specular or None)`` passes per layer, in the layers' order: each layer
        (after ``flat_colour``) is lit by :func:`shade_layer` with ``ambient`` before the
        layers are stacked. None: unlit.

    Returns
    -------
    numpy.ndarray
        float32 ``(H, W, 4)`` premultiplied scene-linear ACEScg RGBA.
    """
    ink = np.asarray(ink, dtype=np.float32)
    if ink.ndim != 3:
        raise ValueError(f"ink must be premultiplied RGBA (H, W, 4), got shape {ink.shape}")
    shape = ink.shape[:2]
    ink = _checked_rgba("ink", ink, shape)
    frame = _plate_rgba(plate, shape)
    if shading is not None and len(shading) != len(layers):
        raise ValueError(f"{len(shading)} shading passes for {len(layers)} layers: one per layer, in their order")
    if layers:
        frame = over(_layer_stack(layers, shape, flat_colour, shading, ambient), frame)
    elif flat_colour is not None:
        raise ValueError("flat_colour was given but there are no layers to paint")
    return over(ink, frame)


def _plate_rgba(plate: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    if plate is None:
        return np.zeros(shape + (4,), np.float32)
    plate = np.asarray(plate, dtype=np.float32)
    if plate.shape == shape + (3,):
        return np.concatenate([plate, np.ones(shape + (1,), np.float32)], axis=2)
    return _checked_rgba("the plate", plate, shape)


def _layer_stack(
    layers: Sequence[tuple[np.ndarray, np.ndarray | None]], shape: tuple[int, int], flat_colour, shading, ambient,
) -> np.ndarray:
    """All layers (painted flat, lit) flattened into one premultiplied RGBA image, nearest (or last) on top."""
    count = len(layers)
    rgba = np.stack([_checked_rgba(f"layer {i}", layer, shape) for i, (layer, _) in enumerate(layers)])
    if flat_colour is not None:
        colours = np.asarray(flat_colour, dtype=np.float32)
        colours = np.broadcast_to(colours, (count, 3)) if colours.shape == (3,) else colours
        if colours.shape != (count, 3):
            raise ValueError(f"flat_colour must be one RGB colour or one per layer ({count}, 3), got {np.shape(flat_colour)}")
        rgba = np.concatenate([colours[:, None, None, :] * rgba[..., 3:4], rgba[..., 3:4]], axis=-1)
    if shading is not None:
        rgba = np.stack([shade_layer(layer, diffuse, specular, ambient=ambient)
                         for layer, (diffuse, specular) in zip(rgba, shading)])

    has_depth = [depth is not None for _, depth in layers]
    if all(has_depth):
        key = np.stack([_checked_depth(i, depth, rgba[i, ..., 3], shape) for i, (_, depth) in enumerate(layers)])
    elif not any(has_depth):
        key = np.broadcast_to(-np.arange(count, dtype=np.float32)[:, None, None], (count,) + shape)
    else:
        raise ValueError(
            f"layers {[i for i, d in enumerate(has_depth) if not d]} have no depth but others do: "
            "either every layer has a depth or none has"
        )
    # Nearest first, ties to the later layer (stable sort over the reversed list), then
    # composite front to back: acc += (1 - acc_alpha) * layer, i.e. acc over layer.
    order = count - 1 - np.argsort(key[::-1], axis=0, kind="stable")
    sorted_rgba = np.take_along_axis(rgba, order[..., None], axis=0)
    result = sorted_rgba[0]
    for layer in sorted_rgba[1:]:  # a loop over layers, each step whole-image
        result = over(result, layer)
    return result


def _checked_depth(index: int, depth: np.ndarray, alpha: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    depth = np.asarray(depth, dtype=np.float32)
    if depth.shape != shape:
        raise ValueError(f"layer {index}'s depth must be {shape}, got {depth.shape}")
    covered = alpha > 0
    if np.isnan(depth[covered]).any():
        raise ValueError(f"layer {index}'s depth is NaN where the layer is visible")
    return np.where(covered, depth, np.inf)


def preview(frame: np.ndarray, *, display: str = DEFAULT_DISPLAY, view: str = DEFAULT_VIEW) -> np.ndarray:
    """Display code values of a premultiplied scene-linear frame, with straight alpha.

    The colour is un-premultiplied before the display transform (a non-linear encoding of
    premultiplied values would darken soft edges), so the result is what
    :func:`celtex.nodes.imageio.write_png8` stores: ``(H, W, 4)`` in [0, 1] for the default
    ``"sRGB - Display"`` / ``"Un-tone-mapped"`` view, painted colours as painted.
    """
    frame = np.asarray(frame, dtype=np.float32)
    if frame.ndim != 3 or frame.shape[2] != 4:
        raise ValueError(f"a frame is premultiplied RGBA (H, W, 4), got shape {frame.shape}")
    alpha = frame[..., 3:4]
    straight = np.divide(frame[..., :3], alpha, out=np.zeros_like(frame[..., :3]), where=alpha > 0)
    encoded = to_display(np.concatenate([straight, alpha], axis=2), display=display, view=view)
    return np.clip(encoded, 0.0, 1.0)


def _read_rgba(path, what: str):
    try:
        image = read_image(path)
    except ImageReadError as exc:
        raise BadInput(f"cannot read the {what}: {exc.message}", file=str(path)) from None
    return image


class CompositeNode(NodeType):
    """Step (f): plate, rendered layers, ink — the finished frame."""

    name = "composite"
    version = 3  # 2: the preview is a node of its own (preview); 3: the shaded mode
    doc = "Composite the plate, the rendered layers (nearer over farther, optionally lit, §9.1) and the ink on top (§3f, §7)."
    environment = (OCIO_CONFIG,)
    inputs = (
        Input("layers", BEAUTY, "rendered layers (R, G, B, A premultiplied, Z depth)", optional=True, multiple=True),
        Input("ink", INK, "the drawing's ink matte from scan"),
        Input("shading", SHADING, "each layer's shading passes from a shade node, in the order of inputs:layers "
              "(read when inputs:shade is not none)", optional=True, multiple=True),
    )
    params = (
        Param("plate", "asset", "", "background plate: one file, or one per frame as time samples; empty for none"),
        Param("plate_colourspace", "string", "sRGB Encoded Rec.709 (sRGB)", "the plate's colour space"),
        Param("flat", "bool", False, "paint the layers in flat_colour instead of their texture (ink-and-paint look)"),
        Param("flat_colour", "color3f", (0.8, 0.35, 0.1), "the flat paint colour, scene-linear"),
        Param("shade", "token", "none", "light the layers with inputs:shading before the ink goes on: none; diffuse "
              "(colour x (ambient + diffuse), the shadow in it); diffuse+specular (and the highlight added)",
              choices=SHADE_MODES, animatable=False),
        Param("ambient", "float", 0.2, "with shade: the share of a layer's colour kept where no light reaches it",
              range=(0.0, 10.0)),
    )
    outputs = (Output("frame", FRAME, "the frame, premultiplied ACEScg RGBA (schemas/files/composite.md)"),)

    @classmethod
    def validate(cls, stage, prim) -> list[str]:
        """A shaded composite needs a light: a shade node's passes on inputs:shading, one per layer."""
        attr = prim.GetAttribute("inputs:shade")
        mode = attr.Get() if attr and attr.HasAuthoredValue() else "none"
        if mode == "none":
            return []
        wires = {name: len(a.GetConnections()) if (a := prim.GetAttribute(f"inputs:{name}")) else 0
                 for name in ("shading", "layers")}
        where = f"{prim.GetPath()}.inputs:shading"
        if not wires["shading"]:
            return [f"{where}: inputs:shade = {mode!r} lights the layers, but nothing is connected here: the shot needs "
                    "a UsdLux light and a shade node (schemas/files/shade.md) whose outputs:shading is connected here, "
                    "one per layer; or set inputs:shade = \"none\""]
        if wires["shading"] != wires["layers"]:
            return [f"{where}: {wires['shading']} connections for the {wires['layers']} of inputs:layers: one shade "
                    "node's passes per layer, in the same order"]
        return []

    def compute(self, ctx) -> None:
        p = ctx.params
        (ink_path,) = ctx.inputs["ink"]
        ink = _read_rgba(ink_path, "ink matte").pixels
        layers = []
        for path in ctx.inputs.get("layers", []):
            image = _read_rgba(path, "rendered layer")
            rgba = np.stack([image.channel(c) for c in "RGBA"], axis=-1)
            layers.append((rgba, image.channel("Z") if "Z" in image.channels else None))
        shading = None
        if p["shade"] != "none":
            shading = []
            for path in ctx.inputs.get("shading", []):
                image = _read_rgba(path, "shading passes")
                if (image.width, image.height) != (ink.shape[1], ink.shape[0]):
                    raise BadInput(f"the shading passes are {image.width}x{image.height}, the drawing "
                                   f"{ink.shape[1]}x{ink.shape[0]}", file=str(path))
                try:
                    diffuse = np.stack([image.channel(f"diffuse.{c}") for c in "RGB"], axis=-1)
                    specular = (np.stack([image.channel(f"specular.{c}") for c in "RGB"], axis=-1)
                                if p["shade"] == "diffuse+specular" else None)
                except ValueError as exc:
                    raise BadInput(f"not a shade node's passes: {exc}", file=str(path)) from None
                shading.append((diffuse, specular))
        plate = None
        if p["plate"]:
            image = _read_rgba(p["plate"], "plate")
            if (image.width, image.height) != (ink.shape[1], ink.shape[0]):
                raise BadInput(f"the plate is {image.width}x{image.height}, the drawing {ink.shape[1]}x{ink.shape[0]}",
                               file=p["plate"])
            plate = to_scene_linear(image.pixels[..., :3], p["plate_colourspace"])
        frame = composite_frame(plate, layers, ink, flat_colour=tuple(p["flat_colour"]) if p["flat"] else None,
                                shading=shading, ambient=p["ambient"])
        write_exr(ctx.output("frame"), frame, ("R", "G", "B", "A"))


class PreviewNode(NodeType):
    """A frame (or any premultiplied scene-linear image) through an OCIO display and view."""

    name = "preview"
    version = 1
    doc = "An 8-bit preview of a premultiplied scene-linear image through an OCIO display and view."
    inputs = (Input("image", (FRAME, BEAUTY), "the composited frame, or a rendered layer"),)
    params = (
        Param("display", "string", DEFAULT_DISPLAY, "OCIO display of the preview"),
        Param("view", "string", DEFAULT_VIEW, "OCIO view of the preview (Un-tone-mapped gives painted colours back)"),
    )
    outputs = (Output("preview", PREVIEW, "8-bit straight-alpha PNG through the display and view (schemas/files/composite.md)"),)
    environment = (OCIO_CONFIG,)  # the view goes through the OCIO config

    def compute(self, ctx) -> None:
        (path,) = ctx.inputs["image"]
        image = _read_rgba(path, "image")
        rgba = np.stack([image.channel(c) for c in "RGBA"], axis=-1)
        try:
            shown = preview(rgba, display=ctx.params["display"], view=ctx.params["view"])
        except ColourError as exc:
            raise BadInput(str(exc)) from None
        write_png8(ctx.output("preview"), shown)
