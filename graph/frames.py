"""Frame lists (``1-23,30-40x2``) and frame-numbered paths (``####``, ``%04d``)."""

from __future__ import annotations

import re


class FrameSpecError(ValueError):
    """A frame list that cannot be parsed (a usage error)."""


_RANGE = re.compile(r"^\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*(?:x\s*(\d+))?)?\s*$")
_HASHES = re.compile(r"#+")
_PRINTF = re.compile(r"%0?(\d*)d")


def parse_frames(spec: str) -> list[int]:
    """``"1-23,30-40x2"`` -> sorted unique frames. ``x N`` steps by N; ranges are inclusive."""
    frames: set[int] = set()
    for part in spec.split(","):
        m = _RANGE.match(part)
        if not m:
            raise FrameSpecError(f"bad frame range {part.strip()!r} in {spec!r} (expected e.g. 1-23,30-40x2)")
        start = int(m.group(1))
        end = int(m.group(2)) if m.group(2) is not None else start
        step = int(m.group(3) or 1)
        if end < start or step < 1:
            raise FrameSpecError(f"bad frame range {part.strip()!r}: the end must not precede the start, the step must be ≥ 1")
        frames.update(range(start, end + 1, step))
    return sorted(frames)


def is_frame_numbered(path: str) -> bool:
    return bool(_HASHES.search(path) or _PRINTF.search(path))


def split_frame_pattern(path: str) -> list[str | None]:
    """``path`` as its literal pieces, with ``None`` where :func:`frame_path` puts a frame
    number (``a.####.exr`` -> ``["a.", None, ".exr"]``), to reason about every file a
    pattern can name without picking frames."""
    pieces: list[str | None] = []
    at = 0
    for m in sorted([*_HASHES.finditer(path), *_PRINTF.finditer(path)], key=lambda m: m.start()):
        pieces += [path[at:m.start()], None]
        at = m.end()
    return [p for p in [*pieces, path[at:]] if p != ""]


def frame_path(path: str, frame: float) -> str:
    """Replace ``####`` (padding = number of #) or ``%04d`` with the frame number."""
    n = int(round(frame))
    path = _HASHES.sub(lambda m: f"{n:0{len(m.group(0))}d}", path)
    return _PRINTF.sub(lambda m: f"{n:0{int(m.group(1) or 0)}d}", path)
