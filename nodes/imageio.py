"""Reading and writing images: the one place celtex talks to OpenImageIO.

Every node reads its scans, textures, plates and EXR passes through :func:`read_image` and
writes through :func:`write_exr` or :func:`write_png8`, so the conventions of DESIGN.md
("Conventions", "Pitfalls") are enforced once:

- pixels are float32 ``(H, W, C)``, always three-dimensional, indexed ``[row, col]`` =
  ``[y, x]`` with the origin at the image's top-left corner;
- what is returned is the file's *display window*; pixels of the display window outside the
  file's data window are 0 (OpenEXR's meaning of "no data");
- every channel of every pixel is decoded, because decoding is the only way a damaged file is
  found (the OpenEXR magic number says nothing about the rest of the file);
- every failure is an :class:`ImageReadError` or :class:`ImageWriteError` carrying the path and
  OpenImageIO's own message; the node layer adds the node and frame.

Writes go to exactly the path given: atomic commit into the cache is the engine's job. A file
written during a node's compute carries the format version and the node's type and version
(:mod:`celtex.graph.provenance`) in its header.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import OpenImageIO as oiio

from celtex.graph.provenance import output_metadata

__all__ = [
    "Image",
    "ImageReadError",
    "ImageWriteError",
    "read_image",
    "resize",
    "write_exr",
    "write_png8",
]


class ImageReadError(OSError):
    """An image could not be read: missing, unreadable, damaged, truncated or rejected."""

    def __init__(self, path: str | Path, message: str) -> None:
        self.path = str(path)
        self.message = message
        super().__init__(f"cannot read image {self.path}: {message}")


class ImageWriteError(OSError):
    """An image could not be written to the path asked for."""

    def __init__(self, path: str | Path, message: str) -> None:
        self.path = str(path)
        self.message = message
        super().__init__(f"cannot write image {self.path}: {message}")


@dataclass(frozen=True)
class Image:
    """Pixels of an image file's display window and what the file says about them.

    Attributes
    ----------
    pixels
        float32 ``(H, W, C)``, ``H`` x ``W`` the display window's size. Integer files are
        normalised to [0, 1] (an 8-bit 255 reads as 1.0).
    channels
        The channel names in file order (``("R", "G", "B", "A")``, ``("Y",)``...).
    colourspace
        The colour space the file declares (OpenImageIO's ``oiio:ColorSpace``), or None.
        An 8-bit scan or texture should still have its colour space declared by the shot.
    straight_alpha
        True where the file stores unassociated alpha (PNG, TIFF, ...): the colour channels
        are returned exactly as stored, not premultiplied. EXR alpha is associated (False).
    data_window, display_window
        ``(x, y, width, height)`` of each window in the file's own coordinates.
    pixel_type
        How the file stores its values, as OpenImageIO names the type (``"uint8"``,
        ``"uint16"``, ``"half"``, ``"float"``...): an integer file's values are encoded
        (sRGB unless it says otherwise), a float file's are usually scene-linear.
    """

    pixels: np.ndarray
    channels: tuple[str, ...]
    colourspace: str | None
    straight_alpha: bool
    data_window: tuple[int, int, int, int]
    display_window: tuple[int, int, int, int]
    pixel_type: str
    attributes: Mapping[str, Any] = field(default_factory=dict)

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    def channel(self, name: str) -> np.ndarray:
        """One channel as an ``(H, W)`` view; ValueError naming the channels that exist."""
        try:
            return self.pixels[..., self.channels.index(name)]
        except ValueError:
            raise ValueError(f"no channel {name!r}; the image has {list(self.channels)}") from None


def _oiio_message(source: Any = None) -> str:
    """OpenImageIO's pending error message (clearing it), safe against undecodable bytes.

    A damaged header can put raw bytes into OIIO's message, and the Python binding then
    raises UnicodeDecodeError instead of returning it.
    """
    try:
        message = source.geterror() if source is not None else oiio.geterror()
    except UnicodeDecodeError as exc:
        message = exc.object.decode("utf-8", errors="replace") if isinstance(exc.object, bytes) else ""
    return message.strip() or "OpenImageIO gave no reason"


def read_image(path: str | Path, *, reject_nonfinite: bool = False) -> Image:
    """Read every channel of an image file's first subimage as float32 ``(H, W, C)``.

    Parameters
    ----------
    path
        The file. Any format OpenImageIO reads (EXR, PNG, TIFF, JPEG...).
    reject_nonfinite
        Raise :class:`ImageReadError` if any pixel value is NaN or infinite. Data passes
        (uv, depth) and beauty images should never hold them; the count is in the message.

    Returns
    -------
    Image
        The display window's pixels, 0 where the data window does not cover it.

    Raises
    ------
    ImageReadError
        Missing, unreadable, damaged or truncated file (with OpenImageIO's message), deep
        data, or non-finite values when ``reject_nonfinite``.
    """
    path = Path(path)
    if not path.is_file():
        raise ImageReadError(path, "no such file" if not path.exists() else "not a regular file")
    # Ask for unassociated alpha to come back as stored: OIIO would otherwise premultiply
    # 8-bit RGBA in its encoded (non-linear) values, which no colour conversion can undo.
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    image_input = oiio.ImageInput.open(str(path), config)
    if image_input is None:
        raise ImageReadError(path, _oiio_message())
    try:
        spec = image_input.spec()
        if spec.deep:
            raise ImageReadError(path, "deep images are not supported")
        if spec.width <= 0 or spec.height <= 0 or spec.nchannels <= 0:
            raise ImageReadError(path, f"empty image ({spec.width}x{spec.height}, {spec.nchannels} channels)")
        data = image_input.read_image(0, 0, 0, spec.nchannels, "float")
        if data is None or image_input.has_error:
            raise ImageReadError(path, _oiio_message(image_input))
        channels = tuple(spec.channelnames)
        colourspace = spec.getattribute("oiio:ColorSpace") or None
        straight = bool(spec.getattribute("oiio:UnassociatedAlpha") or 0)
        attributes = {a.name: a.value for a in spec.extra_attribs}
        data_window = (spec.x, spec.y, spec.width, spec.height)
        display_window = (spec.full_x, spec.full_y, spec.full_width, spec.full_height)
        pixel_type = str(spec.format)
    finally:
        image_input.close()

    data = np.asarray(data, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    if reject_nonfinite:
        bad = int(np.count_nonzero(~np.isfinite(data)))
        if bad:
            raise ImageReadError(path, f"{bad} pixel values are NaN or infinite")
    return Image(
        pixels=_crop_to_display_window(data, data_window, display_window),
        channels=channels,
        colourspace=colourspace,
        straight_alpha=straight,
        data_window=data_window,
        display_window=display_window,
        pixel_type=pixel_type,
        attributes=attributes,
    )


def _crop_to_display_window(
    data: np.ndarray, data_window: tuple[int, int, int, int], display_window: tuple[int, int, int, int],
) -> np.ndarray:
    """Place data-window pixels into a zero display-window canvas (either may overhang)."""
    if data_window == display_window:
        return data
    dx, dy, dw, dh = data_window
    fx, fy, fw, fh = display_window
    out = np.zeros((fh, fw, data.shape[2]), dtype=np.float32)
    x0, x1 = max(dx, fx), min(dx + dw, fx + fw)
    y0, y1 = max(dy, fy), min(dy + dh, fy + fh)
    if x0 < x1 and y0 < y1:
        out[y0 - fy:y1 - fy, x0 - fx:x1 - fx] = data[y0 - dy:y1 - dy, x0 - dx:x1 - dx]
    return out


def _checked_pixels(path: Path, pixels: np.ndarray) -> np.ndarray:
    pixels = np.asarray(pixels)
    if pixels.ndim != 3:
        raise ImageWriteError(
            path, f"pixels must be (height, width, channels), got shape {pixels.shape} "
            "(pass a single channel as (H, W, 1))",
        )
    if pixels.shape[0] == 0 or pixels.shape[1] == 0 or pixels.shape[2] == 0:
        raise ImageWriteError(path, f"empty pixel array of shape {pixels.shape}")
    return pixels


def _write(path: Path, spec: oiio.ImageSpec, pixels: np.ndarray, *, text_metadata: bool = False) -> None:
    # A node's output says what made it (celtex:format, celtex:nodeType, celtex:nodeVersion;
    # celtex.graph.provenance): typed EXR header attributes, or PNG text chunks (text only).
    for name, value in output_metadata().items():
        if spec.getattribute(name) is None:
            spec.attribute(name, str(value) if text_metadata else value)
    output = oiio.ImageOutput.create(str(path))
    if output is None:
        raise ImageWriteError(path, _oiio_message())
    try:
        if not output.open(str(path), spec):
            raise ImageWriteError(path, _oiio_message(output))
        # (H, W, C) always: OIIO reads a 2-D array transposed (DESIGN.md, "Pitfalls").
        if not output.write_image(np.ascontiguousarray(pixels)):
            raise ImageWriteError(path, _oiio_message(output))
    finally:
        output.close()


def write_exr(
    path: str | Path,
    pixels: np.ndarray,
    channels: Sequence[str],
    *,
    pixel_type: Literal["float", "half"] = "float",
    compression: str = "zip",
    attributes: Mapping[str, Any] | None = None,
) -> None:
    """Write ``(H, W, C)`` pixels as a scanline OpenEXR file at exactly ``path``.

    Parameters
    ----------
    path
        Destination; it is written in place (the engine writes to a temporary name and
        commits it).
    pixels
        ``(H, W, C)`` array of any real dtype; stored as ``pixel_type``.
    channels
        ``C`` channel names in order, e.g. ``("R", "G", "B", "A")`` or ``("u", "v")``.
    pixel_type
        ``"float"`` (32-bit; all data passes, which must never be rounded) or ``"half"``.
    compression
        An OpenEXR compression name (``"zip"``, ``"piz"``, ``"none"``...); lossless by default.
    attributes
        Extra header attributes, e.g. ``{"oiio:ColorSpace": "ACEScg"}``.
    """
    path = Path(path)
    pixels = _checked_pixels(path, pixels)
    channels = tuple(channels)
    if len(channels) != pixels.shape[2]:
        raise ImageWriteError(path, f"{len(channels)} channel names {list(channels)} for {pixels.shape[2]} channels")
    if len(set(channels)) != len(channels) or not all(channels):
        raise ImageWriteError(path, f"channel names must be unique and non-empty, got {list(channels)}")
    if pixel_type not in ("float", "half"):
        raise ImageWriteError(path, f"pixel_type must be 'float' or 'half', got {pixel_type!r}")
    height, width, nchannels = pixels.shape
    spec = oiio.ImageSpec(width, height, nchannels, pixel_type)
    spec.channelnames = channels
    if "A" in channels:
        spec.alpha_channel = channels.index("A")
    spec.attribute("compression", compression)
    spec.attribute("DateTime", "")  # no time stamp: the same pixels give the same bytes (cache, farm)
    for name, value in (attributes or {}).items():
        try:
            spec.attribute(name, value)
        except (TypeError, ValueError) as exc:
            raise ImageWriteError(path, f"header attribute {name!r} = {value!r} cannot be stored: {exc}") from None
    _write(path, spec, pixels.astype(np.float32, copy=False))


def write_png8(path: str | Path, pixels: np.ndarray) -> None:
    """Write a preview: display-encoded values in [0, 1] as an 8-bit PNG, rounded.

    ``pixels`` is ``(H, W, C)`` with C = 1 (grey), 2 (grey + alpha), 3 (RGB) or 4 (RGBA),
    already through a display transform (:func:`celtex.nodes.colour.to_display`). Values are
    clipped to [0, 1]; alpha is stored as given (PNG alpha is straight, not premultiplied).
    """
    path = Path(path)
    pixels = _checked_pixels(path, pixels)
    nchannels = pixels.shape[2]
    if nchannels not in (1, 2, 3, 4):
        raise ImageWriteError(path, f"a PNG holds 1 to 4 channels, got {nchannels}")
    encoded = np.round(np.clip(np.nan_to_num(pixels.astype(np.float64)), 0.0, 1.0) * 255.0).astype(np.uint8)
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], nchannels, "uint8")
    spec.channelnames = {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}[nchannels]
    if nchannels in (2, 4):
        spec.alpha_channel = nchannels - 1
        spec.attribute("oiio:UnassociatedAlpha", 1)
    # zlib level 3 and libpng's "up" filter on every row (PNG_FILTER_UP): a 3840 x 1932
    # contact sheet in 0.23 s and 442 KiB, where libpng's defaults (level 6, the best of
    # five filters per row) took 1.0 s for 333 KiB; previews are looked at, not archived
    spec.attribute("png:compressionLevel", 3)
    spec.attribute("png:filter", 0x20)
    _write(path, spec, encoded, text_metadata=True)


def resize(pixels: np.ndarray, width: int, height: int) -> np.ndarray:
    """``pixels`` ``(H, W, C)`` resampled to ``(height, width, C)`` by OpenImageIO's filtered
    resize (``ImageBufAlgo.resize``, its default filter for the scale): a shrink averages
    what it drops instead of aliasing it, as taking every n-th pixel would."""
    pixels = np.ascontiguousarray(pixels, dtype=np.float32)
    if pixels.ndim != 3 or width < 1 or height < 1:
        raise ValueError(f"resize takes (H, W, C) pixels to a positive size, got {pixels.shape} -> {width}x{height}")
    channels = pixels.shape[2]
    source = oiio.ImageBuf(oiio.ImageSpec(pixels.shape[1], pixels.shape[0], channels, oiio.FLOAT))
    source.set_pixels(oiio.ROI(), pixels)
    result = oiio.ImageBufAlgo.resize(source, roi=oiio.ROI(0, width, 0, height, 0, 1, 0, channels))
    if result.has_error:
        raise ValueError(f"resize to {width}x{height} failed: {result.geterror()}")
    return result.get_pixels(oiio.FLOAT).reshape(height, width, channels)
