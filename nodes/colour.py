"""Colour management with OpenColorIO: inputs to scene-linear ACEScg, scene-linear to displays.

DESIGN.md ("Conventions"): EXR data are scene-linear ACEScg; 8-bit inputs (scans, textures,
plates) declare their colour space; previews go through an OCIO display/view.

The config is the one ``$OCIO`` names (a file or an ``ocio://`` built-in), as every OCIO
application reads it; without ``$OCIO``, OCIO's built-in
``studio-config-v2.2.0_aces-v1.3_ocio-v2.4``, named by version and never ``studio-config-latest`` (which moves with OCIO releases: under OCIO 2.5+ it is an
ACES 2.0 config whose views and tone scale differ, so the same shot would preview differently
after an upgrade). It is the newest ACES 1.3 studio config, it needs only OCIO 2.4 (the
project's minimum), and its colour spaces carry the interop aliases OpenImageIO 3 writes into
file headers (``lin_ap1_scene``, ``srgb_rec709_scene``), so a file's declared colour space
resolves without a lookup table. A studio config must have the colour spaces, display and view
the shot names (and ``ACEScg``, celtex's scene-linear space).

The nodes that convert colour declare :data:`OCIO_CONFIG`, so the config's identity
(:func:`config_identity`: a digest of the resolved config and of the files its transforms
read) is part of their cache keys: pointing ``$OCIO`` elsewhere, or editing the config or one
of its LUTs, recomputes them. On a farm every machine must see the same ``$OCIO``: the keys
are computed where the render is started.

The default view is ``"Un-tone-mapped"`` on ``"sRGB - Display"``: a plain inverse of the sRGB
encoding after a gamut conversion, so a colour painted in sRGB comes back as painted (the
paper's ink-and-paint colours, Figure 1a, must survive). The ACES output transforms
(``"ACES 1.0 - SDR Video"`` and the others :func:`views` lists) tone-map and do not.
"""

from __future__ import annotations

import hashlib
import os
from functools import cache

import numpy as np
import PyOpenColorIO as ocio

from celtex.graph.declare import Environment

__all__ = [
    "CONFIG_NAME",
    "DEFAULT_DISPLAY",
    "DEFAULT_VIEW",
    "SCENE_LINEAR",
    "OCIO_CONFIG",
    "ColourError",
    "colourspaces",
    "config",
    "config_identity",
    "config_source",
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


def config_source() -> str:
    """Where the config comes from: ``$OCIO``, else the pinned built-in ``ocio://`` config."""
    return os.environ.get("OCIO") or f"ocio://{CONFIG_NAME}"


def config() -> ocio.Config:
    """The OCIO config in use (:func:`config_source`), loaded once per process and version of
    the config file."""
    return _load(*_current())


def _current() -> tuple[str, tuple[int, int] | None]:
    """The config's source and the (size, mtime) of its file, which cached loads depend on."""
    source = config_source()
    try:
        stat = os.stat(source)
    except OSError:  # an ocio:// built-in (or a missing file, which _load reports)
        return source, None
    return source, (stat.st_size, stat.st_mtime_ns)


@cache
def _load(source: str, stamp: tuple[int, int] | None) -> ocio.Config:  # stamp: part of the cache key
    try:
        return ocio.Config.CreateFromFile(source)
    except (ocio.Exception, ocio.ExceptionMissingFile) as exc:
        raise ColourError(f"cannot load the OCIO config {_describe(source)}: {exc}") from None


def _describe(source: str) -> str:
    return f"$OCIO={source}" if os.environ.get("OCIO") else source


def config_identity() -> str:
    """A digest of the config in use: its resolved text and the content of every file its
    transforms read (LUTs). The same on every machine that sees the same files; it changes when
    ``$OCIO`` names another config, or the config or one of its LUTs is edited. Like OCIO's own
    file cache, a process reads each LUT once."""
    return _identity(*_current())


@cache
def _identity(source: str, stamp: tuple[int, int] | None) -> str:
    try:
        cfg = _load(source, stamp)
    except ColourError as exc:  # keyed as what it is; the nodes that use it fail saying why
        return hashlib.sha256(str(exc).encode()).hexdigest()[:32]
    h = hashlib.sha256(cfg.serialize().encode())
    context = cfg.getCurrentContext()
    for src in sorted(_file_sources(cfg)):
        try:
            path = context.resolveFileLocation(src)
        except ocio.Exception:
            h.update(f"\0{src}: missing".encode())  # a transform that uses it fails with OCIO's message
            continue
        with open(path, "rb") as f:
            h.update(f"\0{src}:".encode() + hashlib.sha256(f.read()).digest())
    return h.hexdigest()[:32]


def _file_sources(cfg: ocio.Config) -> set[str]:
    """The ``src`` of every FileTransform the config's colour spaces, looks, view transforms and
    named transforms use, inside groups too."""
    transforms = []
    for cs in cfg.getColorSpaces():
        transforms += [cs.getTransform(d) for d in (ocio.COLORSPACE_DIR_TO_REFERENCE, ocio.COLORSPACE_DIR_FROM_REFERENCE)]
    for look in cfg.getLooks():
        transforms += [look.getTransform(), look.getInverseTransform()]
    for vt in cfg.getViewTransforms():
        transforms += [vt.getTransform(d) for d in (ocio.VIEWTRANSFORM_DIR_TO_REFERENCE, ocio.VIEWTRANSFORM_DIR_FROM_REFERENCE)]
    for nt in cfg.getNamedTransforms():
        transforms += [nt.getTransform(d) for d in (ocio.TRANSFORM_DIR_FORWARD, ocio.TRANSFORM_DIR_INVERSE)]
    sources: set[str] = set()
    while transforms:
        t = transforms.pop()
        if isinstance(t, ocio.GroupTransform):
            transforms += list(t)
        elif isinstance(t, ocio.FileTransform):
            sources.add(t.getSrc())
    return sources


#: What a node that converts colour reads from the environment: hashed into its key.
OCIO_CONFIG = Environment("ocio", config_identity,
                          f"the OCIO config: $OCIO, else the built-in {CONFIG_NAME}")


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
        raise ColourError(f"unknown colour space {name!r}; the config {_describe(config_source())} has: {', '.join(colourspaces())}")
    return colourspace.getName()


def _check_display(display: str) -> None:
    if display not in displays():
        raise ColourError(f"unknown display {display!r}; the config {_describe(config_source())} has: {', '.join(displays())}")


@cache
def _cpu_processor(current: tuple, transform_key: tuple[str, ...]) -> ocio.CPUProcessor:
    cfg = _load(*current)
    if transform_key[0] == "colourspace":
        processor = cfg.getProcessor(transform_key[1], transform_key[2])
    else:
        _, linear, display, view = transform_key
        processor = cfg.getProcessor(ocio.DisplayViewTransform(src=linear, display=display, view=view))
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
    return _apply(pixels, _cpu_processor(_current(), ("colourspace", source, _resolve_colourspace(SCENE_LINEAR))))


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
    linear = _resolve_colourspace(SCENE_LINEAR)
    return _apply(pixels_linear, _cpu_processor(_current(), ("display", linear, display, view)))
