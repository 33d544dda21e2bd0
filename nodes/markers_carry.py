"""Strokes carried from a key frame to the others: ``celtex markers carry`` (paper §10's
"frame-to-frame coherence").

The paper's artists drew every stroke on every frame (§7). Between neighbouring frames the
drawing moves much as the model does, so a key frame's strokes, moved by the motion of the
model markers they are paired with, land near the ink of another frame, and the trace stage
snaps them on (§4.4). Per stroke and frame:

1. **which model marker** — the pair's model marker on the key frame K is found again on frame
   F as the marker of the same label that lies nearest it on the surface, in st, one lying on
   the other (:func:`corresponding_marker`): selectors count markers by length, which changes
   from frame to frame, but a border or a silhouette keeps to its part of the model. Where
   only a piece of K's border shows on F (the rest hidden), only the part of the stroke along
   that piece is carried (:func:`piece_on`: a border is a fixed curve of the surface, so st
   tells which part). Where two of the key's pairs find the same marker (a border in two
   pieces on K, in one on F), the pair whose marker covers it most nearly keeps it
   (:func:`_claims`); a marker a hand-drawn stroke pairs on F is never taken, and a tool's
   guess on the marker taken steps aside (:func:`_rivals`);
2. **the marker's motion** — both curves are sampled evenly by arc length and matched sample to
   sample (:func:`match_samples`: the direction and, closed, the starting point that bring the
   two shapes, centred, closest: a least-squares fit over every cyclic shift, by FFT; a
   border's direction is told by st instead, :func:`_reversed`);
3. **the stroke's points** (:func:`carry_points`) — each point is put at its nearest sample of
   K's marker, plus its offset from it in the curve's own frame (along the tangent, along the
   normal), and goes to the matched sample of F's marker plus the same offset in F's frame: a
   stroke drawn 3 px outside the model's silhouette stays 3 px outside it, and one reaching
   past a border's end reaches past it as far. The stroke laid on F's marker (no offset
   across) is tried too, and the one that snaps onto more ink kept (:data:`CANDIDATES`);
4. **snapped** onto F's ink by the trace stage (:func:`~celtex.nodes.markers_auto.snap_stroke`,
   the trace node's options on F, widening its reach as ``auto`` does), kept from the first
   stretch on ink to the last (the unsnapped ends of an open stroke are the feature hidden or
   undrawn there; gaps between are a broken line, kept as drawn, as the trace keeps them).

The carried stroke is written on F into the same stroke prim, its pair switched on there and
naming F's marker, with the frame's provenance (``markers_layer.mark_written``: carried from K,
a digest of the points written). A frame whose points a person drew, or edited since a tool
wrote them, is a key and is never overwritten (unless ``--replace``); a frame without a key
holds points derived from its key, and carrying again re-derives them. :func:`cmd_carry` is the
command (added by :mod:`celtex.nodes.commands`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from celtex.graph.errors import BadInput
from celtex.nodes import markers_layer as ml
from celtex.nodes.curves import MarkerCurve
from celtex.nodes.imageio import read_image
from celtex.nodes.markers_auto import (MIN_FOUND, STROKE_SPACING, _markers_file, _resample, _warps, marker_polyline,
                                       snap_stroke)
from celtex.nodes.trace import _stroke_preference, scissors_cost

#: Spacing (px) of the samples along a model marker that carry a stroke's points: the
#: nearest sample is at most a quarter pixel from a point's true nearest point on the curve.
SAMPLE_SPACING = 0.5
#: The rough strokes tried on a frame, as the share of the key's offsets from the model
#: marker kept across the curve: all of it (the drawing deviates from the model as on the key),
#: none (laid on the frame's marker, as ``auto`` does). The one that snaps onto more ink is
#: kept (ties: the one the snap moved least). On the ball shot, carried from the squash of
#: frame 1, the offsets alone left 9-12 % of the stretched frames' outline off the ink, 25 px
#: out; laid on the marker, all of it found ink.
CANDIDATES = (1.0, 0.0)
#: A model marker on frame F is K's if one of the two lies this near the other on the surface
#: (mean st distance from its curve to the other's): F's is K's, or a piece of it (a border
#: partly hidden on F), or holds it (K's piece joined to others on F); the nearest is taken.
#: Measured on the carpet shot, from each design key to its neighbouring frames (68 markers):
#: the one found 0.000-0.026 away; a farther marker of the label 0.03-0.55 away (0.03: the
#: short pieces beside a long one).
MAX_ST_DISTANCE = 0.1
#: A border piece on F covering less than this share of K's marker carries only the part of
#: K's stroke along that piece (:func:`piece_on`) ...
PIECE = 0.9
#: ... if it is at least this long (px). On the carpet shot the 12-14 px pieces of a side
#: border left at the head carried a stroke of two or three points, which snapped onto
#: whichever of the lines meeting there was nearest: one of three onto the wrong one, pulling
#: the texture 20 px (the frame's edge 2.6 px mean off the outline instead of 0.4).
MIN_PIECE = 20.0


def _unit_circle_st(st: np.ndarray, periodic: tuple[bool, bool]) -> np.ndarray:
    """st with each periodic direction put on a circle of circumference 1, so that distances
    wrap round (0.99 is 0.02 from 0.01)."""
    columns = []
    for j, wraps in enumerate(periodic):
        if wraps:
            angle = 2.0 * np.pi * st[:, j]
            columns += [np.cos(angle) / (2.0 * np.pi), np.sin(angle) / (2.0 * np.pi)]
        else:
            columns.append(st[:, j])
    return np.stack(columns, axis=1)


def st_distance(a: MarkerCurve, b: MarkerCurve, periodic: tuple[bool, bool] = (False, False), n: int = 128) -> float:
    """Mean distance in st from ``n`` points along marker ``a`` to the nearest of ``b``'s."""
    t = np.linspace(0.0, 1.0, n, endpoint=not a.closed)
    tb = np.linspace(0.0, 1.0, 4 * n, endpoint=not b.closed)
    sa, sb = _unit_circle_st(a.evaluate_st(t), periodic), _unit_circle_st(b.evaluate_st(tb), periodic)
    return float(cKDTree(sb).query(sa)[0].mean())


def corresponding_marker(marker: MarkerCurve, markers: list[MarkerCurve], periodic: tuple[bool, bool] = (False, False),
                         *, max_distance: float = MAX_ST_DISTANCE) -> tuple[str, MarkerCurve, float] | None:
    """The marker of ``markers`` (another frame's) that is ``marker``: of the same label and
    shape (open, closed), the nearest on the surface, one lying on the other (the smaller of
    :func:`st_distance` both ways), if within ``max_distance``; with its selector on that
    frame and that distance. None when none is."""
    options = [(min(st_distance(marker, m, periodic), st_distance(m, marker, periodic)), selector, m)
               for selector, m in ml.model_selectors(markers) if m.label == marker.label and m.closed == marker.closed]
    if not options:
        return None
    distance, selector, found = min(options, key=lambda o: o[0])
    return (selector, found, distance) if distance <= max_distance else None


def piece_on(marker: MarkerCurve, piece: MarkerCurve, periodic: tuple[bool, bool] = (False, False),
             n: int | None = None) -> tuple[int, int] | None:
    """Where a border marker ``piece`` (another frame's) lies along ``marker`` when it is only
    a piece of it (the rest hidden there): the index range (lo, hi) of ``marker``'s samples
    (``marker_polyline``'s, or ``n`` uniform in t) whose st is nearest the piece's two ends;
    None when the piece covers (nearly) all of it or holds it. A border is a fixed curve on
    the surface (u or v constant), so its st names the same surface point on every frame."""
    if marker.closed or piece.closed:
        return None
    n = n or 32 * marker.n_control
    if st_distance(piece, marker, periodic) >= st_distance(marker, piece, periodic):
        return None  # the piece holds the marker (or is it): the whole of it is carried
    st = _unit_circle_st(marker.evaluate_st(np.linspace(0.0, 1.0, n)), periodic)
    ends = _unit_circle_st(piece.evaluate_st(np.array([0.0, 1.0])), periodic)
    lo, hi = sorted(int(i) for i in cKDTree(st).query(ends)[1])
    return (lo, hi) if hi - lo < PIECE * (n - 1) else None


def match_samples(before: np.ndarray, after: np.ndarray, closed: bool) -> np.ndarray:
    """For curves sampled evenly by arc length at the same count n, the index into ``after``
    of each sample of ``before``: ``after`` read forwards or backwards and, when closed,
    from whichever start brings the two shapes, each centred on its mean, closest in the
    least-squares sense (all n cyclic shifts at once: a cross-correlation by FFT)."""
    n = len(before)
    a, b = before - before.mean(axis=0), after - after.mean(axis=0)
    idx = np.arange(n)
    best, order = np.inf, idx
    for direction in (1, -1):
        if closed:
            flipped = b[(direction * idx) % n]  # flipped[i] = b[direction * i]
            # correlation c(s) = sum_i a_i . flipped_{i+s}
            c = np.real(np.fft.ifft(np.conj(np.fft.fft(a, axis=0)) * np.fft.fft(flipped, axis=0), axis=0)).sum(axis=1)
            shift = int(np.argmax(c))
            candidate = (direction * (idx + shift)) % n
        else:
            candidate = idx if direction == 1 else idx[::-1]
        cost = float(np.sum((b[candidate] - a) ** 2))
        if cost < best:
            best, order = cost, candidate
    return order


def _frames(xy: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangents and normals (the tangent turned +90°) at each sample of a polyline."""
    if closed:
        d = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
    else:
        d = np.gradient(xy, axis=0)
    tangent = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return tangent, np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)


def carry_points(points: np.ndarray, before: np.ndarray, after: np.ndarray, closed: bool, *,
                 across: float = 1.0, reverse: bool | None = None, spacing: float = SAMPLE_SPACING) -> np.ndarray:
    """Move a stroke's points (M, 2) drawn against a model marker's curve ``before`` (a dense
    polyline on the key frame) to where the same marker's curve ``after`` (on another frame)
    puts them: each point's nearest place on ``before`` maps to the matched place on
    ``after`` (:func:`match_samples`, or for an open curve whose direction is known, read
    forwards or, ``reverse``, backwards), its offset from there kept in the curve's own tangent
    and normal directions; the normal part scaled by ``across`` (0: laid on the curve)."""
    length = float(np.linalg.norm(np.diff(np.concatenate([before, before[:1]]) if closed else before, axis=0),
                                  axis=1).sum())
    count = max(int(np.ceil(length / spacing)), 16)
    a, b = _resample(before, spacing, closed, count=count), _resample(after, spacing, closed, count=count)
    if closed or reverse is None:
        b = b[match_samples(a, b, closed)]
    elif reverse:
        b = b[::-1]
    (ta, na), (tb, nb) = _frames(a, closed), _frames(b, closed)
    k = cKDTree(a).query(points)[1]
    offset = points - a[k]
    along, normal = np.einsum("ij,ij->i", offset, ta[k]), np.einsum("ij,ij->i", offset, na[k])
    return b[k] + along[:, None] * tb[k] + across * normal[:, None] * nb[k]


# ------------------------------------------------------------------------------ the shot

@dataclass
class _Carried:
    """One stroke of the key frame to carry: its prim, points, shape and the pairs naming it
    there (with the model marker each names on the key frame)."""

    name: str
    path: str
    xy: np.ndarray
    closed: bool
    pairs: list[tuple[ml.PairSpec, MarkerCurve]]


def _key_strokes(stage, w, key: int, markers: list[MarkerCurve], path: Path, say) -> tuple[list[_Carried], set[str]]:
    """The strokes of warp ``w`` on the key frame that carry can move: paired there with a
    detected model marker by one of the warp's pairs, drawn or made there (not carried there
    themselves); and the paths of the key's strokes that none of its pairs names."""
    strokes = ml.read_strokes(stage, w.strokes, key) if stage.GetPrimAtPath(w.strokes) else {}
    pairs = ml.read_pairs(stage, w.pairs, key) if stage.GetPrimAtPath(w.pairs) else []
    out, unpaired = [], set()
    for name, (xy, closed) in strokes.items():
        stroke_path = f"{w.strokes}/{name}"
        named = [p for p in pairs if p.drawing_path == stroke_path and not p.model.startswith(ml.ST_PREFIX)]
        if not named:
            unpaired.add(stroke_path)
            continue
        origin, came = ml.frame_origin(stage.GetPrimAtPath(stroke_path), key)
        if origin == ml.CARRIED:
            say(f"frame {key}: stroke {stroke_path}: carried there from frame {came}, not a key; carry from "
                f"frame {came}, or edit it on frame {key} to make it one")
            continue
        try:
            out.append(_Carried(name, stroke_path, xy, closed,
                                [(p, ml.select_model_marker(markers, p.model, key)) for p in named]))
        except BadInput as exc:
            raise BadInput(f"frame {key}: stroke {stroke_path}: {exc}", file=str(path)) from None
    return out, unpaired


def carry_markers(shot, cache, key: int, frames: list[int], *, replace: bool = False, warp: str | None = None,
                  min_found: float = MIN_FOUND, say=print) -> Path:
    """Carry the strokes and pairs of key frame ``key`` to ``frames`` and save them in the
    shot's markers layer; ``say`` gets a line per frame and stroke. Returns the file.

    A BadInput (naming the frame and the file, the layer untouched) when the key frame has
    no stroke to carry."""
    from celtex.graph.evaluate import pull

    warps = _warps(shot, warp)
    path = _markers_file(shot, [w.pairs for w in warps] + [w.strokes for w in warps])
    all_frames = list(shot.frames)
    if key not in all_frames:
        raise BadInput(f"--from {key}: no frame {key} in the shot (frames {all_frames[0]}-{all_frames[-1]})",
                       file=str(path))
    stage, stamp = ml.open_markers_file(path)
    entries, _ = pull(shot, key, cache, [w.model_node for w in warps])
    at_key = {w.name: ml.read_marker_layer(entries[w.model_node].files["markers"])[0] for w in warps}
    found = {w.name: _key_strokes(stage, w, key, at_key[w.name], path, say) for w in warps}
    carried = {name: items for name, (items, _) in found.items()}
    paired = {item.path for items in carried.values() for item in items}
    for stroke_path in sorted(set().union(*(unpaired for _, unpaired in found.values())) - paired):
        say(f"frame {key}: stroke {stroke_path}: no pair names it with a model marker there; "
            "nothing says how it moves, not carried")
    if not any(carried.values()):
        scopes = ", ".join(dict.fromkeys(w.strokes for w in warps))
        raise BadInput(f"--from {key}: frame {key} has no key stroke with a pair to carry under {scopes}; draw "
                       f"strokes and pairs there first (or run celtex markers auto --frames {key})", file=str(path))
    for frame in (f for f in frames if f != key):
        entries, _ = pull(shot, frame, cache,
                          list(dict.fromkeys(n for w in warps for n in (w.model_node, w.ink_node))))
        for w in warps:
            if not carried[w.name]:
                continue
            coverage = read_image(entries[w.ink_node].files["ink"]).channel("A")
            cost = scissors_cost(coverage)
            markers, periodic = ml.read_marker_layer(entries[w.model_node].files["markers"])
            trace = shot.nodes[w.trace_node]
            options = {p: shot.param_value(trace, trace.type.param(p), frame) for p in ("band_radius", "snap_radius")}
            claims = _claims(carried[w.name], markers, periodic)
            rivals = _rivals(stage, w, frame, carried[w.name])
            for item in carried[w.name]:
                _carry_one(stage, item, key, frame, all_frames, coverage, cost, claims[item.name], rivals, periodic,
                           prefer=_stroke_preference(stage, item.path, shot.param_value(trace, trace.type.param("prefer"),
                                                                                         frame)),
                           replace=replace, min_found=min_found, say=say, **options)
    backup = ml.save_markers_file(stage, path, stamp)
    say(f"saved {path} (the previous file is {backup.name})")
    return path


def _reversed(marker: MarkerCurve, there: MarkerCurve, piece: tuple[int, int] | None, periodic) -> bool | None:
    """Whether the open border ``there`` runs the other way from ``marker`` (or from its
    samples ``piece``), told by st: its start lies nearer the other's end on the surface.
    None for a closed one (its start and direction come from :func:`match_samples`)."""
    if marker.closed:
        return None
    n = 32 * marker.n_control
    lo, hi = piece if piece is not None else (0, n - 1)
    ends = _unit_circle_st(marker.evaluate_st(np.array([lo, hi]) / (n - 1)), periodic)
    start = _unit_circle_st(there.evaluate_st(np.array([0.0])), periodic)[0]
    return bool(np.linalg.norm(start - ends[1]) < np.linalg.norm(start - ends[0]))


def _claims(items: list[_Carried], markers: list[MarkerCurve], periodic) -> dict[str, list]:
    """Per key stroke, the frame's marker of each of its pairs (:func:`corresponding_marker`),
    None where there is none. Where the key's pairs pair two markers that are one on this
    frame (a border seen in two pieces on the key, in one here), the frame's marker goes to
    the pair whose marker covers the same stretch most nearly (st distance both ways), and
    the other gets None: two strokes on one model marker would pull it two ways."""
    found = {item.name: [corresponding_marker(m, markers, periodic) for _, m in item.pairs] for item in items}
    owner: dict[str, tuple[float, str, int]] = {}
    for item in items:
        for i, ((_, marker), match) in enumerate(zip(item.pairs, found[item.name])):
            if match is not None:
                both = match[2] + st_distance(match[1], marker, periodic)
                if match[0] not in owner or both < owner[match[0]][0]:
                    owner[match[0]] = (both, item.name, i)
    for item in items:
        found[item.name] = [m if m is None or owner[m[0]][1:] == (item.name, i) else None
                            for i, m in enumerate(found[item.name])]
    return found


def _rivals(stage, w, frame: int, items: list[_Carried]) -> dict[str, list[tuple[str, str | None]]]:
    """The frame's other active pairs (not the key strokes'), by the selector they name: each
    pair's path and who made its stroke's points there (:func:`~markers_layer.frame_origin`).
    A carried stroke never takes a model marker a hand-made stroke pairs there, and switches
    off a tool's guess (``auto``'s, an older carry's) on the marker it takes."""
    own = {spec.path for item in items for spec, _ in item.pairs}
    out: dict[str, list[tuple[str, str | None]]] = {}
    for pair in ml.read_pairs(stage, w.pairs, frame):
        if pair.path not in own:
            stroke = stage.GetPrimAtPath(pair.drawing_path)
            out.setdefault(pair.model, []).append((pair.path, ml.frame_origin(stroke, frame)[0] if stroke else None))
    return out


def _carry_one(stage, item: _Carried, key: int, frame: int, all_frames, coverage, cost,
               matches: list, rivals: dict, periodic, *, replace: bool, min_found: float, say, **trace_options) -> None:
    """Carry one key stroke and its pairs to one frame (see the module's steps)."""
    from pxr import UsdGeom

    stroke = UsdGeom.BasisCurves.Get(stage, item.path)
    head = f"frame {frame}: stroke {item.path}"
    origin, came = ml.frame_origin(stroke.GetPrim(), frame)
    if origin == ml.HAND and not replace:
        ml.make_key(stroke, frame)
        say(f"{head}: drawn or edited by hand there (a key); kept, --replace to overwrite it")
        return
    (spec, marker), *_ = item.pairs
    found = matches[0]
    guess, why = None, (f"no model marker here is frame {key}'s {spec.model}: none of label {marker.label} lies "
                        "near it on the surface, or the one that does takes another key stroke's pair")
    hand = [path for path, made in rivals.get(found[0], []) if made == ml.HAND] if found is not None else []
    if hand:
        found, why = None, f"{found[0]} is paired by hand there ({', '.join(hand)})"
    piece = piece_on(marker, found[1], periodic) if found is not None and marker.label.startswith("border") else None
    if piece is not None and found[1].length() < MIN_PIECE:
        found, why = None, (f"only a {found[1].length():.0f} px piece of frame {key}'s {spec.model} shows here "
                            f"({found[0]}), too short to carry a stroke onto")
    if found is not None:
        selector, there, _ = found
        before, points = marker_polyline(marker), item.xy
        if piece is not None:  # only a piece of K's border shows here: carry the stroke's part along it
            points = _resample(points, 1.0, item.closed)  # densely, so that a short piece keeps points
            nearest = cKDTree(before).query(points)[1]
            points = points[(nearest >= piece[0]) & (nearest <= piece[1])]
            before = before[piece[0]:piece[1] + 1]
        reverse = _reversed(marker, there, piece, periodic) if marker.label.startswith("border") else None
        guess = None
        for across in CANDIDATES if len(points) >= 2 else ():
            rough = carry_points(points, before, marker_polyline(there), marker.closed, across=across, reverse=reverse)
            rough = _resample(rough, STROKE_SPACING, item.closed)
            snapped = snap_stroke(coverage, rough, item.closed, rough, cost=cost, keep_gaps=True, **trace_options)
            if snapped is not None and (guess is None or (snapped.found, -snapped.mean_shift) > (guess.found, -guess.mean_shift)):
                guess = snapped
        why = "no ink found along it"
        if guess is not None and guess.found < min_found:
            guess, why = None, f"ink found along {guess.found:.0%} of it, below {min_found:.0%}"
        elif guess is not None and guess.closed != item.closed:
            guess, why = None, "the closed stroke came out open (cut by the image's edge)"
    if guess is None:
        if origin is not None:  # an earlier carry's (or auto's) points there: gone now
            ml.set_stroke_points(stroke, frame, [])
            for pair_spec, _ in item.pairs:
                ml.set_pair_active(stage.GetPrimAtPath(pair_spec.path), frame, False, all_frames)
        say(f"{head}: not carried from frame {key}: {why}")
        return
    ml.set_stroke_points(stroke, frame, guess.xy)
    ml.mark_written(stroke, frame, all_frames, carried_from=key)
    ml.record_confidence(stroke.GetPrim(), frame, confidence=guess.found, mean_shift=guess.mean_shift,
                         frames=all_frames)
    names = []
    for (pair_spec, _), match in zip(item.pairs, matches):
        pair = stage.GetPrimAtPath(pair_spec.path)
        if match is None:
            ml.set_pair_active(pair, frame, False, all_frames)
            continue
        ml.set_pair_model(pair, frame, match[0], all_frames)
        ml.set_pair_active(pair, frame, True, all_frames)
        names.append(f"{pair_spec.path} ({match[0]})")
        for path, made in rivals.get(match[0], []):
            if made != ml.HAND:  # a tool's guess on the same marker steps aside
                ml.set_pair_active(stage.GetPrimAtPath(path), frame, False, all_frames)
                names.append(f"switched off {path} there")
    say(f"{head}: carried from frame {key} ({len(guess.xy)} points, {guess.found:.0%} on ink, snapped "
        f"{guess.mean_shift:.1f} px on average), pair {', '.join(names)}")


def cmd_carry(args) -> int:
    """``celtex markers carry SHOT --from K [--to R] [--replace] [--min-found F] [--warp NODE]``."""
    from celtex.graph.cache import Cache
    from celtex.graph.frames import FrameSpecError, select_frames
    from celtex.graph.shot import ShotError, load_shot

    try:
        shot = load_shot(args.shot, cache_dir=args.cache, node_checks=False)
        frames = select_frames(args.to, shot.frames[0], shot.frames[-1])
        carry_markers(shot, Cache(shot.cache_dir), args.key, frames, replace=args.replace, warp=args.warp,
                      min_found=args.min_found)
    except BadInput as exc:
        where = f" ({exc.file})" if exc.file else ""
        print(f"celtex markers carry: {exc}{where}", file=sys.stderr)
        return 2
    except (OSError, ShotError, FrameSpecError) as exc:
        print(f"celtex markers carry: {exc}", file=sys.stderr)
        return 2
    return 0
