"""Drawing markers guessed from the model: ``celtex markers auto`` (paper §10's future work).

The paper's artists drew every stroke by hand (§7, "about two minutes per frame") and name as
future work guessing "the correspondence between a curve in the drawing and a curve in the
3-D model" (§10). With the crude model roughly posed, each model marker the warp would pair
(ghostbusted, §4.3) already lies near the ink it stands for, so its own fitted image curve is
the rough stroke: :func:`auto_stroke` samples it densely, snaps it onto the ink with the trace
stage (§4.4, :func:`~celtex.nodes.trace.trace_stroke`), keeps the longest stretch where ink
was found and says how sure it is (the share of the curve on ink, the mean distance moved).
:func:`auto_markers` does so for the chosen model markers of each frame and writes strokes and
pairs into the markers layer marked ``celtex:origin = "auto"``, never over what a person
authored unless asked; :func:`cmd_auto` is the command (added by :mod:`celtex.nodes.commands`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from celtex.graph.errors import BadInput
from celtex.nodes.curves import MarkerCurve
from celtex.nodes.imageio import read_image
from celtex.nodes import markers_layer as ml
from celtex.nodes.trace import TraceNode, scissors_cost, trace_stroke

#: Spacing (px) of the rough stroke's points along the model marker, and of the written
#: stroke's points along the trace: well inside the trace's snap radius (10 px), so every
#: stretch of line has a stroke point near it.
STROKE_SPACING = 8.0
#: Below this share of the model marker's curve on ink, no pair is made (``--min-found``).
MIN_FOUND = 0.5
#: The snap radii tried, as multiples of the trace's, until ink is found all along: a roughly
#: posed model lies farther off the ink than an artist's rough stroke. Measured on the ball
#: shot (its model a plain sphere, the drawing squashed and stretched): at 1x, 5 of 12 frames
#: found ink along only 64-94 % of the silhouette; at 1.6x 2 did (77 %, 79 %); at 2.4x all
#: 12 found it all round.
REACH = (1.0, 1.6, 2.4)
DEFAULT_SELECT = ("silhouette:0",)


@dataclass(frozen=True)
class AutoStroke:
    """A drawing stroke guessed from a model marker: its points (on the ink), whether it is
    closed, the share of the marker's curve that found ink and the mean distance (px) of the
    kept trace from the marker's curve."""

    xy: np.ndarray
    closed: bool
    found: float
    mean_shift: float


def _resample(xy: np.ndarray, spacing: float, closed: bool, *, count: int | None = None) -> np.ndarray:
    """Points every ~``spacing`` px of arc length along a polyline (its ends kept; a closed
    one's closing point not repeated), or ``count`` segments' worth evenly spaced."""
    loop = np.concatenate([xy, xy[:1]]) if closed else xy
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(loop, axis=0), axis=1))])
    n = count if count is not None else max(int(round(s[-1] / spacing)), 3 if closed else 1)
    at = np.linspace(0.0, s[-1], n + 1)[:-1] if closed else np.linspace(0.0, s[-1], n + 1)
    return np.stack([np.interp(at, s, loop[:, 0]), np.interp(at, s, loop[:, 1])], axis=1)


def _longest_run(flags: np.ndarray, circular: bool) -> tuple[int, int] | None:
    """(start, length) of the longest run of True in ``flags`` (wrapping round if circular)."""
    if not flags.any():
        return None
    if flags.all():
        return 0, len(flags)
    start = int(np.argmin(flags)) if circular else 0  # a circular run never starts mid-stretch here
    rolled = np.roll(flags, -start)
    best, run_start = (0, 0), None
    for i, f in enumerate(np.append(rolled, False)):
        if f and run_start is None:
            run_start = i
        elif not f and run_start is not None:
            best = max(best, (i - run_start, run_start))
            run_start = None
    return (best[1] + start) % len(flags), best[0]


def marker_polyline(marker: MarkerCurve) -> np.ndarray:
    """A model marker's image curve, densely sampled (32 points per control point)."""
    return marker.evaluate(np.linspace(0.0, 1.0, 32 * marker.n_control, endpoint=not marker.closed))


def auto_stroke(coverage: np.ndarray, marker: MarkerCurve, *, cost: np.ndarray | None = None,
                spacing: float = STROKE_SPACING, reach: tuple[float, ...] = REACH, snap_radius: float = 10.0,
                band_radius: float = 12.0, **trace_options) -> AutoStroke | None:
    """Snap a model marker's image curve onto the ink (§4.4) and keep where ink was found.

    The marker's curve, sampled every ``spacing`` px, is the rough stroke for
    :func:`snap_stroke` (the other options go to it). Of the trace, the longest run of
    snapped points is kept (the whole loop when a closed marker found ink all round).
    """
    dense = marker_polyline(marker)
    return snap_stroke(coverage, _resample(dense, spacing, marker.closed), marker.closed, dense, cost=cost,
                       spacing=spacing, reach=reach, snap_radius=snap_radius, band_radius=band_radius,
                       **trace_options)


def snap_stroke(coverage: np.ndarray, rough: np.ndarray, closed: bool, guide: np.ndarray, *,
                cost: np.ndarray | None = None, spacing: float = STROKE_SPACING, reach: tuple[float, ...] = REACH,
                snap_radius: float = 10.0, band_radius: float = 12.0, keep_gaps: bool = False,
                **trace_options) -> AutoStroke | None:
    """Snap a tool-made rough stroke (evenly spaced points) onto the ink with
    :func:`~celtex.nodes.trace.trace_stroke` (``trace_options`` go to it) and keep where ink
    was found: the longest run of snapped points, or with ``keep_gaps`` everything from the
    first snapped point to the last (a closed stroke traced all round: all of it), the gaps
    between kept as drawn as the trace keeps them. It is resampled every ``spacing`` px.
    ``found`` is the share of the rough stroke's segments that snapped onto ink inside the
    image; ``mean_shift`` the mean distance of the kept trace from ``guide`` (a dense
    polyline: the model marker's curve, or the rough stroke). None when no ink was found.

    The trace is tried with ``snap_radius`` times each factor of ``reach`` in turn (the band
    kept as much wider), until ink is found all along; else the best try is kept.
    """
    best = None
    for factor in reach:
        guess = _snap(coverage, rough, closed, guide, spacing, keep_gaps, cost=cost, snap_radius=snap_radius * factor,
                      band_radius=band_radius + snap_radius * (factor - 1.0), **trace_options)
        if guess is not None and (best is None or guess.found > best.found):
            best = guess
        if best is not None and best.found == 1.0 and best.closed == closed:
            break
    return best


def _snap(coverage, rough, closed, guide, spacing, keep_gaps, **trace_options) -> AutoStroke | None:
    result = trace_stroke(coverage, rough, closed=closed, **trace_options)
    chain, snapped = result.chain, result.snapped
    # the rough stroke's points are evenly spaced, so its segments measure the curve's length
    count = len(rough) if closed else len(rough) - 1
    lost = len(result.unsnapped_segments) + sum(b - a for a, b in (*result.outside, *result.dropped))
    found = max(0.0, 1.0 - lost / count)
    if keep_gaps and snapped.any():
        on = np.flatnonzero(snapped)
        run = (0, len(chain)) if result.closed else (int(on[0]), int(on[-1] - on[0] + 1))
    else:
        run = _longest_run(snapped, result.closed)
    if run is None or run[1] < 2:
        return None
    start, length = run
    kept_closed = result.closed and length == len(chain)
    kept = chain if kept_closed else np.roll(chain, -start, axis=0)[:length]
    mean_shift = float(cKDTree(guide).query(kept)[0].mean())
    return AutoStroke(_resample(kept, spacing, kept_closed), kept_closed, found, mean_shift)


# ------------------------------------------------------------------------------ the shot

def stroke_name(selector: str, layer: str = "") -> str:
    """The prim name of an auto stroke and pair: ``auto_silhouette_0``, ``auto_body_border_u0_1``."""
    return "_".join(["auto", *([layer] if layer else []), *selector.split(":")])


def _markers_file(shot, scopes: list[str]) -> Path:
    """The file of the layer that holds the first of ``scopes`` (the pairs, the strokes)."""
    for scope in scopes:
        prim = shot.stage.GetPrimAtPath(scope)
        for spec in (prim.GetPrimStack() if prim else []):
            if spec.layer.realPath:
                return Path(spec.layer.realPath)
    raise BadInput(f"no layer of the shot defines {' or '.join(scopes)}: define them in markers.usda first")


@dataclass
class Warp:
    """What one warp node pairs, as auto needs it: its model markers' and ink's nodes, its
    pairs scope, the strokes scope of its trace and the trace's options."""

    name: str
    model_node: str
    ink_node: str
    trace_node: str
    pairs: str
    strokes: str


def _warps(shot, only: str | None) -> list[Warp]:
    from celtex.nodes.markers_view import _upstream_of_type, _wire, warp_nodes

    warps = warp_nodes(shot, only)
    out = []
    for w in warps:
        drawing = _wire(shot, w, "drawing_markers")
        trace = _upstream_of_type(shot, drawing, TraceNode.name) if drawing else None
        if trace is None:
            raise BadInput(f"warp {w}: no trace node upstream of its drawing markers; nothing to snap strokes with")
        node = shot.nodes[w]
        out.append(Warp(w.rsplit("/", 2)[-2] if len(warps) > 1 else "", _wire(shot, w, "model_markers"),
                        _wire(shot, trace, "ink"), trace, shot.param_value(node, node.type.param("pairs"), None),
                        shot.param_value(shot.nodes[trace], TraceNode.param("strokes"), None)))
    return out


def _hand_pairs(stage, scope: str, selector: str, frame: int, skip: str) -> list:
    """The pairs a person authored under ``scope`` that pair ``selector`` on ``frame``."""
    from pxr import Usd

    root = stage.GetPrimAtPath(scope)
    out = []
    for prim in (root.GetChildren() if root else []):
        model, active = prim.GetAttribute("celtex:model"), prim.GetAttribute(ml.ACTIVE_ATTR)
        if prim.GetName() == skip or ml.origin_of(prim) == ml.AUTO_ORIGIN or not model:
            continue
        if active and active.HasAuthoredValue() and not active.Get(Usd.TimeCode(frame)):
            continue
        if model.Get(Usd.TimeCode(frame)) == selector:
            out.append(prim)
    return out


def auto_markers(shot, cache, frames: list[int], *, select=DEFAULT_SELECT, replace: bool = False,
                 min_found: float = MIN_FOUND, warp: str | None = None, say=print) -> Path:
    """Guess strokes and pairs for ``select``'s model markers on ``frames`` and save them in
    the shot's markers layer; ``say`` gets a line per frame and marker. Returns the file."""
    from pxr import UsdGeom

    from celtex.graph.evaluate import pull

    warps = _warps(shot, warp)
    path = _markers_file(shot, [w.pairs for w in warps] + [w.strokes for w in warps])
    stage, stamp = ml.open_markers_file(path)
    for w in warps:
        for scope in (w.pairs, w.strokes):
            if not stage.GetPrimAtPath(scope):
                stage.DefinePrim(scope)
    all_frames = list(shot.frames)
    for frame in frames:
        entries, _ = pull(shot, frame, cache, list(dict.fromkeys(n for w in warps for n in (w.model_node, w.ink_node))))
        for w in warps:
            coverage = read_image(entries[w.ink_node].files["ink"]).channel("A")
            cost = scissors_cost(coverage)
            markers, _ = ml.read_marker_layer(entries[w.model_node].files["markers"])
            trace = shot.nodes[w.trace_node]
            options = {p: shot.param_value(trace, trace.type.param(p), frame) for p in ("band_radius", "snap_radius", "prefer")}
            for selector in select:
                name = stroke_name(selector, w.name)
                stroke_path, pair_path = f"{w.strokes}/{name}", f"{w.pairs}/{name}"
                head = f"frame {frame}: {(w.name + ' ') if w.name else ''}{selector}"
                hand = _hand_pairs(stage, w.pairs, selector, frame, name)
                hand += [p for p in (stage.GetPrimAtPath(stroke_path), stage.GetPrimAtPath(pair_path))
                         if p and ml.origin_of(p) != ml.AUTO_ORIGIN]
                made = stage.GetPrimAtPath(stroke_path)
                if made and made not in hand and ml.frame_origin(made, frame)[0] == ml.HAND:
                    hand.append(made)  # auto's stroke, edited by hand on this frame since
                if hand and not replace:
                    say(f"{head}: skipped, authored by hand ({', '.join(str(p.GetPath()) for p in hand)}); "
                        "--replace to replace it")
                    continue
                try:
                    marker = ml.select_model_marker(markers, selector, frame)
                    guess = auto_stroke(coverage, marker, cost=cost, **options)
                except (BadInput, ValueError) as exc:
                    guess, why = None, str(exc)
                else:
                    why = "no ink found along it"
                if guess is not None and guess.found < min_found:
                    guess, why = None, f"ink found along {guess.found:.0%} of it, below {min_found:.0%}"
                elif guess is not None and marker.closed and not guess.closed:
                    guess, why = None, (f"ink found along {guess.found:.0%} of it, not all round: a closed "
                                        "model marker pairs with a closed stroke")
                stroke = UsdGeom.BasisCurves.Get(stage, stroke_path)
                if guess is None:
                    if stroke and ml.origin_of(stroke.GetPrim()) == ml.AUTO_ORIGIN:  # last run's guess: gone here
                        ml.set_stroke_points(stroke, frame, [])
                        pair = stage.GetPrimAtPath(pair_path)
                        if pair:
                            ml.set_pair_active(pair, frame, False, all_frames)
                    say(f"{head}: skipped, {why}")
                    continue
                for prim in hand:  # --replace: the hand-made pair steps aside on this frame
                    if prim.GetAttribute("celtex:model") and str(prim.GetPath()) != pair_path:
                        ml.set_pair_active(prim, frame, False, all_frames)
                fresh = not stroke or ml.origin_of(stroke.GetPrim()) != ml.AUTO_ORIGIN
                stroke = ml.define_stroke(stage, stroke_path, closed=guess.closed) if fresh else stroke
                if fresh:
                    ml.clear_stroke_frames(stroke, all_frames)
                stroke.GetWrapAttr().Set("periodic" if guess.closed else "nonperiodic")
                ml.set_stroke_points(stroke, frame, guess.xy)
                ml.mark_auto(stroke.GetPrim(), frame, confidence=guess.found, mean_shift=guess.mean_shift,
                             frames=all_frames)
                ml.mark_written(stroke, frame, all_frames)
                pair = stage.GetPrimAtPath(pair_path)
                if fresh or not pair:
                    pair = ml.define_pair(stage, pair_path, drawing=stroke_path, model=selector)
                    for f in all_frames:
                        ml.set_pair_active(pair, f, f == frame, all_frames)
                ml.set_pair_active(pair, frame, True, all_frames)
                ml.mark_auto(pair)
                say(f"{head}: wrote {stroke_path} ({'closed' if guess.closed else 'open'}, {len(guess.xy)} points, "
                    f"{guess.found:.0%} on ink, moved {guess.mean_shift:.1f} px on average) and pair {pair_path}")
    backup = ml.save_markers_file(stage, path, stamp)
    say(f"saved {path} (the previous file is {backup.name})")
    return path


def cmd_auto(args) -> int:
    """``celtex markers auto SHOT [--frames R] [--select …] [--replace] [--min-found F]``."""
    from celtex.graph.cache import Cache
    from celtex.graph.frames import FrameSpecError, select_frames
    from celtex.graph.shot import ShotError, load_shot

    select = tuple(s.strip() for s in args.select.split(",") if s.strip()) if args.select else DEFAULT_SELECT
    bad = [s for s in select if not ml.SELECTOR.match(s) or s.startswith(ml.ST_PREFIX)]
    try:
        if bad:
            raise BadInput(f"--select: {', '.join(bad)} is no model marker selector (e.g. silhouette:0,border:u0)")
        shot = load_shot(args.shot, cache_dir=args.cache, node_checks=False)
        frames = select_frames(args.frames, shot.frames[0], shot.frames[-1])
        auto_markers(shot, Cache(shot.cache_dir), frames, select=select, replace=args.replace,
                     min_found=args.min_found, warp=args.warp)
    except (BadInput, OSError, ShotError, FrameSpecError) as exc:
        print(f"celtex markers auto: {exc}", file=sys.stderr)
        return 2
    return 0
