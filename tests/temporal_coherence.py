"""Temporal coherence, measured against ground truth: how much the texture swims.

The paper claims its animations show no boiling or swimming: the texture stays on the
character from frame to frame (§1, §7). With ground truth — each frame's drawing made by a
3-D deformation of the model, so its uv-image is the exact st of every pixel — an estimate's
error at a *surface point* p, ``E_f(p) = st_est - st_true`` at the pixel where frame f sees
p, is the texture's slip there. Swimming is that slip changing between frames; what the
truth's own motion explains (p moving across the image, the drawing changing shape) is
taken out by comparing each pixel of frame f+1 with the pixel of frame f that sees the same
surface point (the nearest true st), not the same pixel.

Reported inside the drawing's outline and along it (within ``OUTLINE_BAND_PX`` of the
truth's outline, where a 2-D warp's markers pull), in st units (0.01 is 1 % of the texture).
Used by tests/test_temporal_coherence.py and bench/coherence.py, which builds the sequences
of bench/truth_cases.py for every method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

OUTLINE_BAND_PX = 3.0


@dataclass(frozen=True)
class FrameST:
    """One frame of a sequence: the truth's and an estimate's uv-images (``u``, ``v``, ``id``)."""

    truth: dict
    estimate: dict


def _st(image: dict, mask: np.ndarray) -> np.ndarray:
    return np.stack([image["u"][mask], image["v"][mask]], axis=1).astype(np.float64)


def _wrapped(d: np.ndarray, periodic: tuple[bool, bool]) -> np.ndarray:
    for axis in np.flatnonzero(periodic):
        d[..., axis] = (d[..., axis] + 0.5) % 1.0 - 0.5
    return d


def _pixel_st(image: dict, seen: np.ndarray, periodic: tuple[bool, bool]) -> float:
    """The st one pixel step spans (median over horizontal and vertical neighbours both seen)."""
    st = np.stack([image["u"], image["v"]], axis=-1).astype(np.float64)
    steps = [(st[:, 1:] - st[:, :-1])[seen[:, 1:] & seen[:, :-1]], (st[1:] - st[:-1])[seen[1:] & seen[:-1]]]
    step = np.linalg.norm(_wrapped(np.concatenate(steps), periodic), axis=1)
    return float(np.median(step)) if len(step) else 0.0


def _seen(frame: FrameST) -> np.ndarray:
    return (frame.truth["id"] > 0) & (frame.estimate["id"] > 0)


def _slip(frame: FrameST, periodic: tuple[bool, bool]) -> tuple[np.ndarray, np.ndarray]:
    """True st and slip (estimate - truth) of every pixel the truth and the estimate both cover."""
    seen = _seen(frame)
    st_true = _st(frame.truth, seen)
    return st_true, _wrapped(_st(frame.estimate, seen) - st_true, periodic)


def matched_slip(reference: FrameST, other: FrameST, periodic: tuple[bool, bool]) -> tuple[np.ndarray, np.ndarray]:
    """For every pixel ``reference`` sees, the slip of ``other`` at the pixel that sees the same
    surface point (the nearest true st), and whether there is one: a match farther than two
    pixels' worth of st (a point ``other`` does not show, hidden by a fold or the outline) is not."""
    st_ref, _ = _slip(reference, periodic)
    st_other, slip_other = _slip(other, periodic)
    if not len(st_other):
        return np.zeros_like(st_ref), np.zeros(len(st_ref), bool)
    copies = [np.zeros(2)] + [np.eye(2)[axis] * sign for axis in np.flatnonzero(periodic) for sign in (-1.0, 1.0)]
    tree = cKDTree(np.concatenate([st_other + c for c in copies]))
    distance, index = tree.query(st_ref)
    close = distance <= 2.0 * max(_pixel_st(other.truth, _seen(other), periodic), 1e-9)
    return slip_other[index % len(st_other)], close


def _near_outline(frame: FrameST) -> np.ndarray:
    """Whether each pixel the frame sees lies within OUTLINE_BAND_PX of the truth's outline."""
    return distance_transform_edt(frame.truth["id"] > 0)[_seen(frame)] <= OUTLINE_BAND_PX


def _figures(name: str, change: np.ndarray, band: np.ndarray) -> dict[str, float]:
    along = change[band] if band.any() else np.full(1, np.nan)
    return {f"{name}_inside_mean": float(change.mean()), f"{name}_inside_p95": float(np.percentile(change, 95)),
            f"{name}_outline_mean": float(np.mean(along)), f"{name}_outline_p95": float(np.percentile(along, 95))}


def swim(frames: list[FrameST], periodic: tuple[bool, bool]) -> dict[str, float]:
    """The sequence's swimming and boiling, inside the outline and along it (mean, 95th percentile).

    *swim*: |E_f(p) - E_(f-1)(p)|, the slip's change from one frame to the next at a surface
    point. A smooth motion moves the slip smoothly too, so it shrinks as frames come closer.
    *boil*: |E_(f-1)(p) - 2 E_f(p) + E_(f+1)(p)|, its second difference: what is left once a
    steady drift is taken out, the jitter the eye reads as boiling (a marker fitted with
    another control-point count, a pair whose phase or direction jumps).
    """
    if len(frames) < 3:
        raise ValueError(f"swim needs at least 3 frames, got {len(frames)}")
    first, second, first_band, second_band = [], [], [], []
    for k, frame in enumerate(frames):
        _, own = _slip(frame, periodic)
        band = _near_outline(frame)
        before, has_before = matched_slip(frame, frames[k - 1], periodic) if k else (own, np.zeros(len(own), bool))
        if k:
            first.append(np.linalg.norm(_wrapped(own - before, periodic), axis=1)[has_before])
            first_band.append(band[has_before])
        if 0 < k < len(frames) - 1:
            after, has_after = matched_slip(frame, frames[k + 1], periodic)
            both = has_before & has_after
            second.append(np.linalg.norm(_wrapped(before - 2 * own + after, periodic), axis=1)[both])
            second_band.append(band[both])
    change = np.concatenate(first)
    if not len(change):
        raise ValueError("no surface point is seen in two consecutive frames")
    return {**_figures("swim", change, np.concatenate(first_band)),
            **_figures("boil", np.concatenate(second), np.concatenate(second_band)), "pixels": int(len(change))}
