"""Scanning the line art into an ink matte (paper §3, step a).

A scanned pixel mixes the ink and the paper in linear light, in proportion to how much of the
pixel the ink covers: ``C = a·K + (1 − a)·P`` (K the ink's colour, P the paper's). So the ink
coverage ``a`` is recovered *linearly in scene-linear values*, never in the scan's 8-bit
encoding, and the ink's own colour, premultiplied, is ``a·K = C − (1 − a)·P``. The result is the
line art as a premultiplied RGBA layer that the composite (§3f, §7) puts over everything, and
whose coverage the trace (§4.4) snaps to.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from celtex.graph.declare import NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.colour import OCIO_CONFIG, to_scene_linear
from celtex.nodes.imageio import ImageReadError, read_image, write_exr
from celtex.nodes.kinds import INK

__all__ = ["ACESCG_LUMINANCE", "ScanNode", "ink_matte", "lightness"]

# Luminance (Y) weights of ACEScg (AP1 primaries, D60 white): the middle row of its
# RGB-to-XYZ matrix, published with ACES (S-2014-004).
ACESCG_LUMINANCE = np.array([0.2722287168, 0.6740817658, 0.0536895174], dtype=np.float32)


def _scene_linear_rgb(pixels: np.ndarray, colourspace: str, alpha_premultiplied: bool) -> np.ndarray:
    """``(H, W, 1|2|3|4)`` scan to ``(H, W, 3)`` scene-linear RGB, composited over white."""
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] not in (1, 2, 3, 4):
        raise ValueError(f"a scan must be (height, width, 1|2|3|4 channels), got shape {pixels.shape}")
    if not np.isfinite(pixels).all():
        raise ValueError("the scan holds NaN or infinite values")
    nchannels = pixels.shape[2]
    colour = pixels[..., :1].repeat(3, axis=2) if nchannels in (1, 2) else pixels[..., :3]
    alpha = pixels[..., -1:] if nchannels in (2, 4) else None
    if alpha is not None and alpha_premultiplied:
        colour = np.divide(colour, alpha, out=np.zeros_like(colour), where=alpha > 0)
    linear = to_scene_linear(colour, colourspace)
    if alpha is not None:
        # Line art on a transparent background: lay it on white paper, as if scanned.
        linear = alpha * linear + (1.0 - alpha)
    return linear


def lightness(
    linear_rgb: np.ndarray, *, invert: bool = False, paper_colour: np.ndarray | None = None,
) -> np.ndarray:
    """How much a scene-linear pixel looks like paper: 1 on the paper, 0 on full-strength ink.

    Without ``paper_colour`` it is the luminance Y (``1 − Y`` when ``invert``: light ink on
    dark card). With ``paper_colour`` P (scene-linear RGB) it is ``1 − |C − P| / |K − P|``,
    the distance from the paper relative to the distance from the paper to black ink
    K = 0 (to white, K = 1, when ``invert``): it removes a tinted paper and finds coloured
    ink of the paper's own brightness, and for ink mixed with paper it falls linearly with
    the coverage.
    """
    if paper_colour is None:
        y = linear_rgb @ ACESCG_LUMINANCE
        return 1.0 - y if invert else y
    ink = np.ones(3, np.float32) if invert else np.zeros(3, np.float32)
    span = float(np.linalg.norm(ink - paper_colour))
    if span < 1e-6:
        raise ValueError(f"the paper colour {paper_colour.tolist()} is the ink's own colour; no ink can be told from it")
    return 1.0 - np.linalg.norm(linear_rgb - paper_colour, axis=-1) / span


def ink_matte(
    pixels: np.ndarray,
    *,
    colourspace: str,
    black_point: float = 0.05,
    white_point: float = 0.7,
    invert: bool = False,
    paper_colour: tuple[float, float, float] | None = None,
    min_speck_area: float = 4.0,
    alpha_premultiplied: bool = False,
) -> np.ndarray:
    """The ink of a scanned drawing as a premultiplied scene-linear RGBA matte (§3a).

    Parameters
    ----------
    pixels
        The scan, ``(H, W, C)`` with C = 1 (grey), 2 (grey + alpha), 3 (RGB) or 4 (RGBA), as
        :func:`celtex.nodes.imageio.read_image` returns it. Alpha (line art on a transparent
        background) is composited over white paper first.
    colourspace
        The scan's colour space, e.g. ``"sRGB Encoded Rec.709 (sRGB)"``.
    black_point, white_point
        Levels of :func:`lightness` (scene-linear: luminance without ``paper_colour``): at or
        below ``black_point`` a pixel is all ink (coverage 1), at or above ``white_point`` it
        is paper (coverage 0), linear between, as ink and paper mix in linear light. Set
        ``white_point`` below the darkest paper grain and ``black_point`` at or above the ink.
    invert
        The ink is lighter than the paper (white lines on dark card).
    paper_colour
        The paper's colour, RGB in ``colourspace``: coverage then grows with the distance
        from it (see :func:`lightness`), which removes tinted paper.
    min_speck_area
        Connected pieces of ink (8-connected, counting every pixel with coverage > 0) whose
        ink area, the sum of their coverage in px², is below this are dust and are removed.
        0 keeps everything.
    alpha_premultiplied
        The input's colour is premultiplied by its alpha (an EXR scan), not straight (PNG).

    Returns
    -------
    numpy.ndarray
        float32 ``(H, W, 4)``: A is the ink coverage in [0, 1], RGB the ink's scene-linear
        ACEScg colour premultiplied by A (0 where A is 0).
    """
    if not 0.0 <= black_point < white_point:
        raise ValueError(f"need 0 <= black_point < white_point, got black_point={black_point}, white_point={white_point}")
    if min_speck_area < 0:
        raise ValueError(f"min_speck_area must be >= 0, got {min_speck_area}")
    linear = _scene_linear_rgb(pixels, colourspace, alpha_premultiplied)
    paper = None
    if paper_colour is not None:
        paper_in = np.asarray(paper_colour, dtype=np.float32)
        if paper_in.shape != (3,):
            raise ValueError(f"paper_colour must be an RGB triple, got {paper_colour!r}")
        paper = to_scene_linear(paper_in, colourspace)
    light = lightness(linear, invert=invert, paper_colour=paper)
    coverage = np.clip((white_point - light) / (white_point - black_point), 0.0, 1.0).astype(np.float32)
    if min_speck_area > 0:
        coverage = _remove_specks(coverage, min_speck_area)

    # Unmix the paper: a·K = C − (1 − a)·P, kept within [0, a] per channel.
    if paper is None:
        paper = np.zeros(3, np.float32) if invert else np.ones(3, np.float32)
    a = coverage[..., None]
    ink = np.clip(linear - (1.0 - a) * paper, 0.0, a)
    return np.concatenate([ink, a], axis=2).astype(np.float32)


def _remove_specks(coverage: np.ndarray, min_area: float) -> np.ndarray:
    """Zero the 8-connected ink components whose summed coverage is below ``min_area``."""
    labels, count = ndimage.label(coverage > 0, structure=np.ones((3, 3), bool))
    if count == 0:
        return coverage
    area = ndimage.sum_labels(coverage, labels, index=np.arange(1, count + 1))
    keep = np.concatenate([[False], area >= min_area])
    return np.where(keep[labels], coverage, 0.0).astype(np.float32)


class ScanNode(NodeType):
    """Step (a) of the paper's process: the scanned drawing becomes an ink matte."""

    name = "scan"
    version = 1
    doc = "Turn a scanned line-art image into a premultiplied scene-linear ink matte (§3a)."
    frame_varying = False
    environment = (OCIO_CONFIG,)
    params = (
        Param("art", "asset", "", "the scan: one file per frame as time samples (celtex new writes them from art/####.png); any format OpenImageIO reads"),
        Param("colourspace", "string", "sRGB Encoded Rec.709 (sRGB)", "the scan's colour space (an OCIO name or alias)"),
        Param("black_point", "float", 0.05, "lightness at and below which a pixel is all ink", range=(0.0, 1.0)),
        Param("white_point", "float", 0.7, "lightness at and above which a pixel is paper", range=(0.0, 1.0)),
        Param("invert", "bool", False, "light lines on a dark ground"),
        Param("remove_paper_colour", "bool", False, "measure ink as distance from paper_colour instead of darkness"),
        Param("paper_colour", "color3f", (1.0, 1.0, 1.0), "the paper's colour to remove, RGB in the scan's colour space"),
        Param("min_speck_area", "float", 4.0, "remove ink specks smaller than this many pixels", range=(0.0, None)),
    )
    outputs = (Output("ink", INK, "R, G, B premultiplied ink colour and A ink coverage, ACEScg (schemas/files/scan.md)"),)

    def compute(self, ctx) -> None:
        p = ctx.params
        if not p["art"]:
            raise BadInput("inputs:art names no scan")
        try:
            image = read_image(p["art"])
        except ImageReadError as exc:
            raise BadInput(exc.message, file=p["art"]) from None
        if (image.width, image.height) != tuple(ctx.resolution):
            raise BadInput(f"the scan is {image.width}x{image.height}, the shot is {ctx.resolution[0]}x{ctx.resolution[1]}",
                           file=p["art"])
        matte = ink_matte(image.pixels, colourspace=p["colourspace"], black_point=p["black_point"],
                          white_point=p["white_point"], invert=p["invert"],
                          paper_colour=tuple(p["paper_colour"]) if p["remove_paper_colour"] else None,
                          min_speck_area=p["min_speck_area"])
        write_exr(ctx.output("ink"), matte, ("R", "G", "B", "A"))
