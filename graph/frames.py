"""Frame lists (``1-23,30-40x2``) and frame-numbered paths (``####``, ``#``, ``@``, ``%04d``).

A frame list is parsed into ranges and checked against the shot's range *as ranges*, before
any frame number is produced: ``1-1000000000`` is refused at once, naming the part outside
the shot, instead of first listing a billion frames.
"""

from __future__ import annotations

import re
from dataclasses import dataclass


class FrameSpecError(ValueError):
    """A frame list that cannot be parsed, or that asks for frames outside the shot (a usage error)."""


_RANGE = re.compile(r"^\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*(?:x\s*(-?\d+))?)?\s*$")
#: ``#`` alone is four digits (as oiiotool and Nuke read it), a run of two or more ``#`` that
#: many digits, each ``@`` one digit, ``%0Nd`` / ``%d`` as printf.
_PATTERN = re.compile(r"#+|@+|%0?(\d*)d")


@dataclass(frozen=True)
class FrameRange:
    """``start-end`` inclusive, every ``step``-th frame (``start-endxstep``)."""

    start: int
    end: int
    step: int = 1

    @property
    def last(self) -> int:
        """The last frame the range holds (``end`` rounded down onto the step)."""
        return self.start + (self.end - self.start) // self.step * self.step

    def clip(self, lo: int, hi: int) -> FrameRange | None:
        """The part of the range inside ``[lo, hi]`` (same step), or None when empty."""
        first = self.start if self.start >= lo else self.start + -(-(lo - self.start) // self.step) * self.step
        last = min(self.last, hi)
        last = first + (last - first) // self.step * self.step if last >= first else last
        return FrameRange(first, last, self.step) if first <= last else None

    def __str__(self) -> str:
        if self.start == self.last:
            return str(self.start)
        return f"{self.start}-{self.last}" + (f"x{self.step}" if self.step != 1 else "")


def parse_ranges(spec: str) -> list[FrameRange]:
    """``"1-23,30-40x2"`` -> its ranges, checked (nothing is expanded). ``x N`` steps by N."""
    if not spec.strip():
        raise FrameSpecError("empty frame list (expected e.g. 1-23,30-40x2)")
    ranges = []
    for part in spec.split(","):
        m = _RANGE.match(part)
        if not m:
            raise FrameSpecError(f"bad frame range {part.strip()!r} in {spec!r} (expected e.g. 1-23,30-40x2)")
        start = int(m.group(1))
        end = int(m.group(2)) if m.group(2) is not None else start
        step = int(m.group(3) or 1)
        if step < 1:
            raise FrameSpecError(f"bad frame range {part.strip()!r}: the step must be 1 or more, not {step}")
        if end < start:
            raise FrameSpecError(f"bad frame range {part.strip()!r}: the end must not precede the start")
        ranges.append(FrameRange(start, end, step))
    return ranges


def parse_frames(spec: str) -> list[int]:
    """``"1-23,30-40x2"`` -> sorted unique frames (for a list already known to be small,
    such as ``celtex new --frames``; a request against a shot goes through :func:`select_frames`)."""
    return sorted({f for r in parse_ranges(spec) for f in range(r.start, r.end + 1, r.step)})


def select_frames(spec: str | None, first: int, last: int) -> list[int]:
    """The frames of ``spec`` (all of ``first``-``last`` when None), refused with a
    :class:`FrameSpecError` naming the ranges outside the shot's range ``first``-``last``
    before anything is expanded."""
    if spec is None:
        return list(range(first, last + 1))
    ranges = parse_ranges(spec)
    outside = [str(part) for r in ranges for part in (r.clip(r.start, first - 1), r.clip(last + 1, r.last)) if part]
    if outside:
        one = len(outside) == 1 and outside[0].lstrip("-").isdigit()
        raise FrameSpecError(f"{'frame' if one else 'frames'} {', '.join(outside)} {'lies' if one else 'lie'} "
                             f"outside the shot's range {first}-{last}")
    return sorted({f for r in ranges for f in range(r.start, r.end + 1, r.step)})


def is_frame_numbered(path: str) -> bool:
    return bool(_PATTERN.search(path))


def split_frame_pattern(path: str) -> list[str | None]:
    """``path`` as its literal pieces, with ``None`` where :func:`frame_path` puts a frame
    number (``a.####.exr`` -> ``["a.", None, ".exr"]``), to reason about every file a
    pattern can name without picking frames."""
    pieces: list[str | None] = []
    at = 0
    for m in _PATTERN.finditer(path):
        pieces += [path[at:m.start()], None]
        at = m.end()
    return [p for p in [*pieces, path[at:]] if p != ""]


def frame_path(path: str, frame: float) -> str:
    """``path`` with its frame pattern replaced by the frame number: ``#`` is four digits,
    ``##``… as many digits as ``#``, ``@`` one digit each, ``%04d`` as printf. The one
    function every frame-numbered path goes through."""
    n = int(round(frame))

    def digits(m: re.Match) -> str:
        token = m.group(0)
        if token.startswith("%"):
            width = int(m.group(1) or 0)
        elif token == "#":
            width = 4
        else:
            width = len(token)
        return f"{n:0{width}d}"

    return _PATTERN.sub(digits, path)
