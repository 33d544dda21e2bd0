"""Colour management with OpenColorIO: inputs to scene-linear ACEScg, scene-linear to displays.

DESIGN.md ("Conventions"): EXR data are scene-linear ACEScg; 8-bit inputs (scans, textures,
plates) declare their colour space; previews go through an OCIO display/view.

The config is OCIO's built-in ``studio-config-v2.2.0_aces-v1.3_ocio-v2.4``, named by version
and never ``studio-config-latest`` (which moves with OCIO releases: under OCIO 2.5+ it is an
ACES 2.0 config whose views and tone scale differ, so the same shot would preview differently
after an upgrade). It is the newest ACES 1.3 studio config, it needs only OCIO 2.4 (the
project's minimum), and its colour spaces carry the interop aliases OpenImageIO 3 writes into
file headers (``lin_ap1_scene``, ``srgb_rec709_scene``), so a file's declared colour space
resolves without a lookup table.

The default view is ``"Un-tone-mapped"`` on ``"sRGB - Display"``: a plain inverse of the sRGB
encoding after a gamut conversion, so a colour painted in sRGB comes back as painted (the
paper's ink-and-paint colours, Figure 1a, must survive). The ACES output transforms
(``"ACES 1.0 - SDR Video"`` and the others :func:`views` lists) tone-map and do not.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import PyOpenColorIO as ocio

__all__ = [
    "CONFIG_NAME",
    "DEFAULT_DISPLAY",
    "DEFAULT_VIEW",
    "SCENE_LINEAR",
    "ColourError",
    "colourspaces",
    "config",
    "displays",
    "to_display",
    "to_scene_linear",
    "views",
]

CONFIG_NAME = "studio-config-v2.2.0_aces-v1.3_ocio-v2.4"
SCENE_LINEAR = "ACEScg"
DEFAULT_DISPLAY = "sRGB - Display"
DEFAULT_VIEW = "Un-tone-mapped"


class ColourError(ValueError):
    """An unknown colour space, display or view name, or pixels of the wrong shape."""


@cache
def config() -> ocio.Config:
    """The pinned built-in OCIO config (loaded once per process)."""
    return ocio.Config.CreateFromFile(f"ocio://{CONFIG_NAME}")


def colourspaces() -> tuple[str, ...]:
    """Names of every colour space in the config (aliases resolve too)."""
    return tuple(cs.getName() for cs in config().getColorSpaces())


def displays() -> tuple[str, ...]:
    """Names of the config's displays."""
    return tuple(config().getDisplays())


def views(display: str = DEFAULT_DISPLAY) -> tuple[str, ...]:
    """Names of the views of ``display`` (ACES tone-mapped ones, ``Un-tone-mapped``, ``Raw``)."""
    _check_display(display)
    return tuple(config().getViews(display))


def _resolve_colourspace(name: str) -> str:
    colourspace = config().getColorSpace(name) if name else None
    if colourspace is None:
        raise ColourError(f"unknown colour space {name!r}; the config {CONFIG_NAME} has: {', '.join(colourspaces())}")
    return colourspace.getName()


def _check_display(display: str) -> None:
    if display not in displays():
        raise ColourError(f"unknown display {display!r}; the config {CONFIG_NAME} has: {', '.join(displays())}")


@cache
def _cpu_processor(transform_key: tuple[str, ...]) -> ocio.CPUProcessor:
    if transform_key[0] == "colourspace":
        processor = config().getProcessor(transform_key[1], transform_key[2])
    else:
        _, display, view = transform_key
        processor = config().getProcessor(
            ocio.DisplayViewTransform(src=SCENE_LINEAR, display=display, view=view)
        )
    return processor.getDefaultCPUProcessor()


def _apply(pixels: np.ndarray, processor: ocio.CPUProcessor) -> np.ndarray:
    """Run an OCIO processor over the RGB of ``(..., 3|4)`` pixels; alpha is copied."""
    pixels = np.asarray(pixels)
    if pixels.ndim < 1 or pixels.shape[-1] not in (3, 4):
        raise ColourError(f"pixels must be (..., 3) RGB or (..., 4) RGBA, got shape {pixels.shape}")
    out = np.array(pixels, dtype=np.float32, copy=True, order="C")
    rgb = np.ascontiguousarray(out[..., :3]).reshape(-1, 3)
    processor.applyRGB(rgb)  # in place
    out[..., :3] = rgb.reshape(out.shape[:-1] + (3,))
    return out


def to_scene_linear(pixels: np.ndarray, colourspace: str) -> np.ndarray:
    """Convert RGB(A) pixels from ``colourspace`` to scene-linear ACEScg, float32.

    Parameters
    ----------
    pixels
        ``(..., 3)`` or ``(..., 4)``; the colour channels are taken as straight (not
        premultiplied) values, as 8-bit files store them. Alpha is returned unchanged.
    colourspace
        A colour space name or alias of the config, e.g. ``"sRGB Encoded Rec.709 (sRGB)"``,
        ``"srgb_tx"``, or OpenImageIO's ``"srgb_rec709_scene"`` (from
        :attr:`celtex.nodes.imageio.Image.colourspace`).
    """
    source = _resolve_colourspace(colourspace)
    return _apply(pixels, _cpu_processor(("colourspace", source, SCENE_LINEAR)))


def to_display(pixels_linear: np.ndarray, *, display: str = DEFAULT_DISPLAY, view: str = DEFAULT_VIEW) -> np.ndarray:
    """Encode scene-linear ACEScg RGB(A) for a display through an OCIO display/view.

    The default (``"sRGB - Display"``, ``"Un-tone-mapped"``) gives painted sRGB colours back as
    painted; pass ``view="ACES 1.0 - SDR Video"`` for the ACES tone-mapped look. Alpha is
    returned unchanged, so composite premultiplied pixels over a background first (the
    composite's plate) before previewing partly transparent ones. Values are display code
    values, usually in [0, 1], ready for :func:`celtex.nodes.imageio.write_png8`.
    """
    _check_display(display)
    if view not in config().getViews(display):
        raise ColourError(f"unknown view {view!r} for display {display!r}; it has: {', '.join(views(display))}")
    return _apply(pixels_linear, _cpu_processor(("display", display, view)))
