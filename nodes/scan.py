"""Scanning the line art into an ink matte (paper §3, step a).

A scanned pixel mixes the ink and the paper in linear light, in proportion to how much of the
pixel the ink covers: ``C = a·K + (1 − a)·P`` (K the ink's colour, P the paper's). So the ink
coverage ``a`` is recovered *linearly in scene-linear values*, never in the scan's 8-bit
encoding, and the ink's own colour, premultiplied, is ``a·K = C − (1 − a)·P``. The result is the
line art as a premultiplied RGBA layer that the composite (§3f, §7) puts over everything, and
whose coverage the trace (§4.4) snaps to.

A photographed drawing has no one paper colour P: the light falls off across the sheet, the
lens vignettes, the paper is tinted. So P is measured per region, a *flat field*
(:func:`paper_field`): the scan with its ink closed over (a morphological closing wider than
any stroke), then the median over a window twice as wide, which the light and the paper's
tint follow and the strokes and the grain do not. Dividing it out makes the paper lightness 1
everywhere (:func:`lightness`). The levels are then measured too (:func:`auto_levels`): the
paper's level and grain per region, and the ink's level on the strokes' solid cores (a
pencil's grey); the default levels sit at the same fractions of the way from that ink to
that paper as they do from black ink to white paper, and the white point stays below the
paper's noise floor, so grain and faint graphite dust read as paper.
"""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
from scipy import ndimage

from celtex.graph.declare import NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.colour import OCIO_CONFIG, to_scene_linear
from celtex.nodes.imageio import ImageReadError, read_image, write_exr
from celtex.nodes.kinds import INK

__all__ = ["ACESCG_LUMINANCE", "Levels", "ScanNode", "auto_levels", "ink_matte", "lightness", "paper_field"]

# Luminance (Y) weights of ACEScg (AP1 primaries, D60 white): the middle row of its
# RGB-to-XYZ matrix, published with ACES (S-2014-004).
ACESCG_LUMINANCE = np.array([0.2722287168, 0.6740817658, 0.0536895174], dtype=np.float32)

#: The widest stroke or solid patch of ink, px, the flat field assumes by default. The line
#: art at hand draws strokes up to 10 px wide (../shared/testdata/lineart/jostc/rough).
DEFAULT_INK_WIDTH = 24.0
#: The levels' defaults, as lightness with the paper at 1 and black ink at 0: all ink at and
#: below 5 %, paper at and above 70 % (clear of a scan's paper grain). Measured levels
#: (:func:`auto_levels`) put them at the same fractions of the way from the ink to the paper.
BLACK_POINT, WHITE_POINT = 0.05, 0.7
#: Paper is never read as ink: the white point stays this many noise deviations below the
#: paper's level (Gaussian grain passes it once in 30 000 pixels; specks that small go).
NOISE_SIGMAS = 4.0
#: The least noise deviation assumed, in lightness: a quarter of an 8-bit step at white, so
#: clean digital paper (no grain at all) still has a floor above rounding.
MIN_NOISE = 0.25 / 255.0
#: The ink's level is measured on the strokes' solid cores (see :func:`auto_levels`): ink
#: darker than this fraction of the way from the paper to the darkest 1 % of the ink ...
DARK_INK = 0.5
#: ... whose 8 neighbours are no lighter than this fraction of that way above it (a flat
#: bottom: the pencil's grain, not the sides of a thin anti-aliased stroke) ...
FLAT_CORE = 0.15
#: ... making up at least this share of the dark ink. A drawing of thin strokes only (their
#: darkest pixels still part paper) has too few, and its ink is taken as black.
CORE_SHARE = 0.05


class Levels(NamedTuple):
    """Levels of a lightness image measured by :func:`auto_levels`: the paper's level and
    noise deviation (per pixel where measured per region), and the ink's level."""

    paper: np.ndarray | float  # the paper's lightness (about 1 after a flat field)
    ink: float                 # the ink's lightness: the strokes' solid cores
    noise: np.ndarray | float  # the paper's noise deviation (robust), in lightness

    def points(self) -> tuple[np.ndarray | float, np.ndarray | float]:
        """``(black_point, white_point)``: the default levels (:data:`BLACK_POINT`,
        :data:`WHITE_POINT`) as fractions of the way from the ink to the paper, the white
        point held :data:`NOISE_SIGMAS` noise deviations below the paper."""
        span = self.paper - self.ink
        white = np.minimum(self.ink + WHITE_POINT * span, self.paper - NOISE_SIGMAS * self.noise)
        black = np.minimum(self.ink + BLACK_POINT * span, white - MIN_NOISE)
        return black, white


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


def _grid(window: int) -> tuple[int, int]:
    """Cells a quarter of ``window`` wide, and the odd number of them across the window."""
    step = max(1, window // 4)
    return step, 2 * (window // (2 * step)) + 1


def _blocks(plane: np.ndarray, step: int) -> np.ndarray:
    """``plane`` cut into ``step`` x ``step`` blocks, ``(rows, cols, step * step)``; the last
    blocks padded with the edge values."""
    height, width = plane.shape
    cells = (-(-height // step), -(-width // step))
    padded = np.pad(plane, ((0, cells[0] * step - height), (0, cells[1] * step - width)), mode="edge")
    return padded.reshape(cells[0], step, cells[1], step).transpose(0, 2, 1, 3).reshape(*cells, step * step)


def _to_pixels(coarse: np.ndarray, shape: tuple[int, int], step: int) -> np.ndarray:
    """Bilinear interpolation from the centres of the blocks to the pixel centres (held
    beyond the end blocks), as two small matrix products."""
    def weights(cells, pixels):
        where = np.clip((np.arange(pixels) + 0.5) / step - 0.5, 0, cells - 1)
        low = np.minimum(np.floor(where).astype(np.int64), max(cells - 2, 0))
        matrix = np.zeros((pixels, cells))
        matrix[np.arange(pixels), low] = 1 - (where - low)
        matrix[np.arange(pixels), np.minimum(low + 1, cells - 1)] += where - low
        return matrix

    return weights(coarse.shape[0], shape[0]) @ coarse @ weights(coarse.shape[1], shape[1]).T


def _regional_median(plane: np.ndarray, window: int, where: np.ndarray | None = None) -> np.ndarray:
    """The median of ``plane`` over a ``window``-px square about every pixel, approximately:
    medians of blocks a quarter of the window wide, their median over the window, bilinearly
    interpolated back to the pixels. Linear in the pixels whatever the window. With ``where``,
    only those pixels count; a window without any takes the median of all that count."""
    step, size = _grid(window)
    if where is None:
        coarse = ndimage.median_filter(np.median(_blocks(plane, step), axis=2), size=size, mode="nearest")
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN blocks and windows
            coarse = np.pad(np.nanmedian(_blocks(np.where(where, plane, np.nan), step), axis=2), size // 2, mode="edge")
            coarse = np.nanmedian(np.lib.stride_tricks.sliding_window_view(coarse, (size, size)), axis=(2, 3))
        coarse = np.where(np.isnan(coarse), np.nanmedian(coarse) if np.isfinite(coarse).any() else 0.0, coarse)
    return _to_pixels(coarse, plane.shape, step)


def _region(ink_width: float) -> tuple[int, int]:
    """The widest ink the flat field closes over, px, and the window the paper is measured over."""
    if not ink_width > 0:
        raise ValueError(f"ink_width must be positive, got {ink_width}")
    size = int(np.ceil(ink_width)) + 1
    return size, 2 * size


def paper_field(linear_rgb: np.ndarray, *, ink_width: float = DEFAULT_INK_WIDTH, invert: bool = False) -> np.ndarray:
    """The paper's scene-linear colour at every pixel of a scan, ``(H, W, 3)``: a flat field.

    Per channel, on blocks a quarter of the window (twice ``ink_width``) wide: each block's
    lightest value (darkest with ``invert``, the ink being the light part) is its paper
    wherever any of it is paper, so strokes narrower than a block vanish (a grey dilation at
    the blocks' scale); a grey closing (opening) of those by more than ``ink_width`` lays the
    paper over the blocks that wider strokes and patches fill; the median over the window
    then removes the rest of the ink and evens out the grain's upper envelope, and follows
    the light across the sheet, its fall-off to the corners and the paper's tint.
    Interpolated back to the pixels, bilinearly. The envelope sits a little above the paper's
    mean (about 2.5 grain deviations); :func:`auto_levels` measures the paper again after it.
    """
    size, window = _region(ink_width)
    step, across = _grid(window)
    linear_rgb = np.asarray(linear_rgb, dtype=np.float32)
    close = ndimage.grey_opening if invert else ndimage.grey_closing
    out = np.empty_like(linear_rgb)
    for channel in range(linear_rgb.shape[2]):
        blocks = _blocks(linear_rgb[..., channel], step)
        coarse = blocks.min(axis=2) if invert else blocks.max(axis=2)
        coarse = close(coarse, size=-(-size // step) + 1, mode="nearest")
        coarse = ndimage.median_filter(coarse, size=across, mode="nearest")
        out[..., channel] = _to_pixels(coarse, linear_rgb.shape[:2], step)
    return out


def lightness(
    linear_rgb: np.ndarray, *, invert: bool = False, paper_colour: np.ndarray | None = None,
    paper: np.ndarray | None = None,
) -> np.ndarray:
    """How much a scene-linear pixel looks like paper: 1 on the paper, 0 on full-strength ink.

    Without ``paper_colour`` or ``paper`` it is the luminance Y (``1 − Y`` when ``invert``:
    light ink on dark card). With ``paper_colour`` P (scene-linear RGB) it is
    ``1 − |C − P| / |K − P|``, the distance from the paper relative to the distance from the
    paper to black ink K = 0 (to white, K = 1, when ``invert``): it removes a tinted paper and
    finds coloured ink of the paper's own brightness, and for ink mixed with paper it falls
    linearly with the coverage. With ``paper``, a flat field ``(H, W, 3)`` (:func:`paper_field`),
    it is the luminance of the scan white-balanced to its paper, ``Y(C / P)``: 1 on the paper
    however it is lit or tinted, linear in the coverage of a grey ink. With ``invert`` it is
    ``Y((1 − C) / (1 − P))``: the dark card's unevenness is divided out, the light ink is
    taken as white wherever it lies.
    """
    if paper is not None:
        if invert:
            linear_rgb, paper = 1.0 - linear_rgb, 1.0 - paper
        balanced = np.divide(linear_rgb, paper, out=np.ones_like(linear_rgb), where=paper > 1e-6)
        return balanced @ ACESCG_LUMINANCE
    if paper_colour is None:
        y = linear_rgb @ ACESCG_LUMINANCE
        return 1.0 - y if invert else y
    ink = np.ones(3, np.float32) if invert else np.zeros(3, np.float32)
    span = float(np.linalg.norm(ink - paper_colour))
    if span < 1e-6:
        raise ValueError(f"the paper colour {paper_colour.tolist()} is the ink's own colour; no ink can be told from it")
    return 1.0 - np.linalg.norm(linear_rgb - paper_colour, axis=-1) / span


def auto_levels(light: np.ndarray, *, window: int | None = None) -> Levels:
    """The paper's level and noise, and the ink's level, measured on a lightness image.

    Most of a sheet of line art is paper, so the paper is the median lightness and its noise
    the median absolute deviation from it, scaled to a Gaussian's deviation and at least
    :data:`MIN_NOISE`: over the whole image, or with ``window`` over a square that wide about
    each pixel (:func:`_regional_median`), as a photograph's noise grows where its light is
    dim; measured again leaving out the ink so found and 2 px about it. The ink is what lies
    :data:`NOISE_SIGMAS` deviations below the paper; where its dark part (:data:`DARK_INK` of
    the way to its darkest 1 %) is flat (:data:`FLAT_CORE`) it is the strokes' solid cores,
    and their median lightness is the ink's level: a pencil's grey, its grain averaged out.
    Thin anti-aliased strokes have no such cores (:data:`CORE_SHARE`), nor has a sheet without
    ink: their ink is black (lightness 0), and :meth:`Levels.points` gives the defaults.
    """
    light = np.asarray(light, dtype=np.float64)

    def paper_statistics(where):
        if window is None:
            paper = float(np.median(light[where]))
            return paper, max(1.4826 * float(np.median(np.abs(light[where] - paper))), MIN_NOISE)
        paper = _regional_median(light, window, where)
        return paper, np.maximum(1.4826 * _regional_median(np.abs(light - paper), window, where), MIN_NOISE)

    # measured once over everything, then again over the paper alone: away from the ink found
    # and its soft edges, which would otherwise count as grain where strokes crowd
    paper, noise = paper_statistics(np.ones(light.shape, bool))
    clear = light < paper - NOISE_SIGMAS * noise
    if clear.any() and not clear.all():
        paper, noise = paper_statistics(~ndimage.binary_dilation(clear, iterations=2))
        clear = light < paper - NOISE_SIGMAS * noise
    if not clear.any():
        return Levels(paper=paper, ink=0.0, noise=noise)
    darkest = float(np.percentile(light[clear], 1.0))
    span = paper - darkest
    dark = light < paper - DARK_INK * span
    flat = ndimage.maximum_filter(light, size=3, mode="nearest") - light <= FLAT_CORE * span
    core = dark & flat
    ink = float(np.median(light[core])) if core.any() and core.sum() >= CORE_SHARE * dark.sum() else 0.0
    return Levels(paper=paper, ink=ink, noise=noise)


def ink_matte(
    pixels: np.ndarray,
    *,
    colourspace: str,
    black_point: float | None = None,
    white_point: float | None = None,
    flat_field: bool = True,
    ink_width: float = DEFAULT_INK_WIDTH,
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
        Levels of :func:`lightness`, both or neither: at or below ``black_point`` a pixel is
        all ink (coverage 1), at or above ``white_point`` it is paper (coverage 0), linear
        between, as ink and paper mix in linear light. Set ``white_point`` below the darkest
        paper grain and ``black_point`` at or above the ink. Left out, they are measured
        (:func:`auto_levels`, :meth:`Levels.points`): :data:`BLACK_POINT` and
        :data:`WHITE_POINT` of the way from the scan's ink to its paper, per region, the white
        point below the paper's noise floor. Black ink on clean white paper gets the defaults.
    flat_field
        Measure the paper per region (:func:`paper_field`) and divide it out, so uneven light,
        vignetting and tinted paper read as paper (lightness 1). Off, the paper is uniform:
        white (black with ``invert``), or ``paper_colour``.
    ink_width
        The widest stroke or solid patch of ink, px, for the flat field: darker patches wider
        than this read as paper in shadow.
    invert
        The ink is lighter than the paper (white lines on dark card).
    paper_colour
        The paper's colour, RGB in ``colourspace``, uniform over the scan: coverage then grows
        with the distance from it (see :func:`lightness`), which removes tinted paper and finds
        coloured ink. It replaces the flat field (the paper is then given, not measured).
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
    manual = black_point is not None or white_point is not None
    if manual and (black_point is None or white_point is None):
        raise ValueError("give both black_point and white_point, or neither (levels measured from the scan)")
    if manual and not 0.0 <= black_point < white_point:
        raise ValueError(f"need 0 <= black_point < white_point, got black_point={black_point}, white_point={white_point}")
    if min_speck_area < 0:
        raise ValueError(f"min_speck_area must be >= 0, got {min_speck_area}")
    linear = _scene_linear_rgb(pixels, colourspace, alpha_premultiplied)
    if paper_colour is not None:
        paper_in = np.asarray(paper_colour, dtype=np.float32)
        if paper_in.shape != (3,):
            raise ValueError(f"paper_colour must be an RGB triple, got {paper_colour!r}")
        paper = to_scene_linear(paper_in, colourspace)
        light = lightness(linear, invert=invert, paper_colour=paper)
    elif flat_field:
        paper = paper_field(linear, ink_width=ink_width, invert=invert)
        light = lightness(linear, invert=invert, paper=paper)
    else:
        paper = np.zeros(3, np.float32) if invert else np.ones(3, np.float32)
        light = lightness(linear, invert=invert)
    if not manual:
        window = _region(ink_width)[1] if flat_field and paper_colour is None else None
        black_point, white_point = auto_levels(light, window=window).points()
    coverage = np.clip((white_point - light) / (white_point - black_point), 0.0, 1.0).astype(np.float32)
    if min_speck_area > 0:
        coverage = _remove_specks(coverage, min_speck_area)

    # Unmix the paper: a·K = C − (1 − a)·P, kept within [0, a] per channel.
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
    version = 2  # 2: the paper measured per region (flat field), levels measured (levels = "auto")
    doc = "Turn a scanned line-art image into a premultiplied scene-linear ink matte (§3a)."
    frame_varying = False
    environment = (OCIO_CONFIG,)
    params = (
        Param("art", "asset", "", "the scan: one file per frame as time samples (celtex new writes them from art/####.png); any format OpenImageIO reads"),
        Param("colourspace", "string", "sRGB Encoded Rec.709 (sRGB)", "the scan's colour space (an OCIO name or alias)"),
        Param("flat_field", "bool", True, "measure the paper per region and divide it out, so uneven light, "
              "vignetting and tinted paper read as paper (off: the paper is uniform white)"),
        Param("ink_width", "float", DEFAULT_INK_WIDTH, "the widest stroke or solid patch of ink, px: darker "
              "patches wider than this read as paper in shadow (flat_field)", range=(1.0, None)),
        Param("levels", "token", "auto", "auto: the paper's noise floor and the ink's level measured on the scan; "
              "manual: black_point and white_point", choices=("auto", "manual")),
        Param("black_point", "float", BLACK_POINT, "levels = manual: lightness (paper = 1) at and below which a pixel "
              "is all ink", range=(0.0, 1.0)),
        Param("white_point", "float", WHITE_POINT, "levels = manual: lightness (paper = 1) at and above which a pixel "
              "is paper", range=(0.0, 1.0)),
        Param("invert", "bool", False, "light lines on a dark ground"),
        Param("remove_paper_colour", "bool", False, "measure ink as distance from paper_colour instead of "
              "darkness (the paper is then uniform: no flat field)"),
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
        manual = p["levels"] == "manual"
        matte = ink_matte(image.pixels, colourspace=p["colourspace"],
                          black_point=p["black_point"] if manual else None,
                          white_point=p["white_point"] if manual else None,
                          flat_field=p["flat_field"], ink_width=p["ink_width"], invert=p["invert"],
                          paper_colour=tuple(p["paper_colour"]) if p["remove_paper_colour"] else None,
                          min_speck_area=p["min_speck_area"])
        write_exr(ctx.output("ink"), matte, ("R", "G", "B", "A"))
