"""Text on review images (the contact row, ``celtex markers preview``): legible labels and
wrapped paragraphs.

Glyphs are drawn by OpenImageIO's ``ImageBufAlgo.render_text`` with the font its wheel
bundles, so it needs no display or system fonts. Each label sits on a light, nearly opaque
box so that it reads on ink, on the uv-image and on other curves alike, and is placed at the
first of its candidate anchors where its box overlaps no label already drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Label box: background colour and opacity, and the margin (px) round the glyphs.
BOX_COLOUR, BOX_OPACITY, BOX_MARGIN = (1.0, 1.0, 1.0), 0.85, 2


@dataclass(frozen=True)
class Label:
    """A text at one of ``anchors`` ((x, y) image pixels, in order of preference): its box
    is placed beside the anchor (above right, below right, above left, below left, the first
    that is free), kept inside the image."""

    text: str
    anchors: Sequence[tuple[float, float]]
    colour: tuple[float, float, float]


def text_extent(text: str, size: int) -> tuple[int, int, int, int]:
    """The glyphs' box (x0, y0, x1, y1) relative to the text origin on its baseline."""
    import OpenImageIO as oiio

    roi = oiio.ImageBufAlgo.text_size(text, size, "")
    if roi.xend < roi.xbegin:  # empty text
        return 0, 0, 0, 0
    return roi.xbegin, roi.ybegin, roi.xend, roi.yend


def _render(image: np.ndarray, texts: Sequence[tuple[int, int, str, tuple[float, float, float]]], size: int) -> None:
    """Draw texts (origin x, baseline y, text, colour) onto an (H, W, 3) float image, in place."""
    import OpenImageIO as oiio

    if not texts:
        return
    height, width = image.shape[:2]
    buf = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(image, dtype=np.float32))
    for x, y, text, colour in texts:
        if not oiio.ImageBufAlgo.render_text(buf, int(x), int(y), text, size, "", tuple(float(c) for c in colour)):
            raise RuntimeError(f"OpenImageIO cannot draw text: {buf.geterror()}")
    image[...] = buf.get_pixels(oiio.FLOAT)[..., :3]


def _box(image: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> None:
    region = image[max(y0, 0):max(y1, 0), max(x0, 0):max(x1, 0)]
    region[...] = region * (1 - BOX_OPACITY) + np.asarray(BOX_COLOUR) * BOX_OPACITY


def draw_labels(image: np.ndarray, labels: Sequence[Label], *, size: int = 13) -> list[tuple[int, int, int, int]]:
    """Draw labels onto an (H, W, 3) float image in place; returns their boxes (x0, y0, x1, y1)."""
    height, width = image.shape[:2]
    placed: list[tuple[int, int, int, int]] = []
    texts = []
    for label in labels:
        gx0, gy0, gx1, gy1 = text_extent(label.text, size)
        w, h = gx1 - gx0 + 2 * BOX_MARGIN, gy1 - gy0 + 2 * BOX_MARGIN
        options = []
        for ax, ay in label.anchors:
            for left, top in ((round(ax) + 3, round(ay) - 3 - h), (round(ax) + 3, round(ay) + 3),
                              (round(ax) - 3 - w, round(ay) - 3 - h), (round(ax) - 3 - w, round(ay) + 3)):
                x0 = int(np.clip(left, 0, max(width - w, 0)))
                y0 = int(np.clip(top, 0, max(height - h, 0)))
                options.append((x0, y0, x0 + w, y0 + h))
        free = [b for b in options if not any(b[0] < c[2] and c[0] < b[2] and b[1] < c[3] and c[1] < b[3] for c in placed)]
        box = (free or options)[0]
        placed.append(box)
        _box(image, *box)
        texts.append((box[0] + BOX_MARGIN - gx0, box[1] + BOX_MARGIN - gy0, label.text, label.colour))
    _render(image, texts, size)
    return placed


def wrap(text: str, width: int, size: int) -> list[str]:
    """``text`` broken into lines no wider than ``width`` px (a longer word stands alone)."""
    lines: list[str] = []
    for paragraph in text.splitlines() or [""]:
        line = ""
        for word in paragraph.split():
            trial = f"{line} {word}" if line else word
            x0, _, x1, _ = text_extent(trial, size)
            if line and x1 - x0 > width:
                lines.append(line)
                line = word
            else:
                line = trial
        lines.append(line)
    return lines


def _line_height(size: int) -> int:
    return int(round(size * 1.3))


def paragraphs_height(texts: Sequence[str], width: int, *, size: int = 13, margin: int = 8) -> int:
    """The height (px) :func:`draw_paragraphs` needs for ``texts`` on an image ``width`` px wide."""
    lines = sum(len(wrap(text, width - 2 * margin, size)) for text in texts)
    return 2 * margin + lines * _line_height(size) + len(texts) * (_line_height(size) // 2)


def draw_paragraphs(image: np.ndarray, paragraphs: Sequence[tuple[str, tuple[float, float, float]]], *,
                    size: int = 13, margin: int = 8) -> None:
    """Write paragraphs (text, colour) top to bottom onto an (H, W, 3) float image, wrapped to
    its width, in place; what does not fit is cut at the bottom edge."""
    height, width = image.shape[:2]
    line_height = _line_height(size)
    y = margin + size
    texts = []
    for text, colour in paragraphs:
        for line in wrap(text, width - 2 * margin, size):
            if y > height - margin:
                break
            texts.append((margin, y, line, colour))
            y += line_height
        y += line_height // 2
    _render(image, texts, size)
