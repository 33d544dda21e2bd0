"""Markers rebuilt by celtex alone: ``celtex markers auto`` (and ``carry``) on the sample
shots with their strokes and pairs removed (issue 12, "what must be measured").

For each shot, a copy with every stroke and pair of its ``markers.usda`` removed gets its
markers back two ways:

- ``auto``: ``celtex markers auto`` on every frame;
- ``auto+carry``: ``auto`` on the shot's key frames only, every other frame carried
  (``celtex markers carry``) from its nearest key (the earlier on a tie);
- ``hand keys+carry``: the artist's own strokes and pairs of the sample kept on the key
  frames only (what a user has once the keys are drawn or corrected), every other frame
  carried from its nearest key: carry measured alone;

then its layer is rendered through the graph, and per frame it prints:

- ``edge mean`` / ``edge p95``: the distance (px) from the render's alpha = 0.5 contour to
  the designed ink (the shot's ``make_shot.py``: the ball's outline, every ink line of the
  carpet, the fish's body outline);
- ``touch``: the strokes a user still has to touch on the frame (the issue's count), ``off``
  plus ``unpaired``. A pair's stroke is judged by its trace (the stroke snapped onto the ink,
  as the render uses it): it is ``off`` if the render's edge along it (the contour points
  nearest that trace, within 3 px, where at least half the trace runs within 3 px of the
  contour) lies more than 1 px mean off the designed ink; where no contour runs along it (a
  line inside the layer), if the trace itself does. Each chosen model marker of the frame
  that ``auto`` could not pair (too little ink along it), or key stroke ``carry`` could not
  carry to it (too little ink; not where the frame has no such marker), is ``unpaired``. The
  goal: 0 on the ball, at most 1 on the carpet;
- ``wrong line``: stricter, not in ``touch``: pairs whose trace lies more than 1 px mean off
  the designed line it stands for (the line of its model marker's label), such as a stroke
  snapped onto a neighbouring line, which is on ink and may leave the edge where it should be.

The selections are what a user picks from ``celtex markers list``: the ball's and the fish
body's outline (``silhouette:0``); on the carpet the two longest silhouettes, the two longest
pieces of each side border, the front and back borders. Keys: the ball's and the fish's
first frame, the carpet's design keys (1, 4, 7, 10, 12).

Run: ``.venv/bin/python bench/bench_markers_auto.py [--shots ball,carpet,fish]
[--ways auto,auto+carry,"hand keys+carry"]`` (a few minutes a shot). Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from sample_shots import alpha_edge, copy_sample_shot, load_design  # noqa: E402

#: A contour point belongs to the stroke nearest it if within this distance (px).
ALONG = 3.0
#: A stroke runs along the contour if this share of it lies within ``ALONG`` of it; else it is
#: a line inside the layer (or where the contour only touches it at a junction) and is judged
#: by where it lies itself.
RUNS_ALONG = 0.5
#: A stroke is off if its stretch of the contour lies farther than this (px, mean) from the design.
OFF = 1.0


@dataclass(frozen=True)
class Shot:
    name: str
    render: str                 # the Render node whose layer is measured
    warp: str | None            # the warp whose markers are rebuilt (None: every warp)
    select: tuple[str, ...]
    keys: tuple[int, ...]

    def lines(self, frame: int) -> list[tuple[str, np.ndarray]]:
        """The designed ink centrelines of a frame, densely sampled, each with the label of
        the model marker it stands for (``silhouette``, ``border:u0`` ...)."""
        design = load_design(self.name)
        if self.name == "ball":
            return [("silhouette", design.outline(frame, n=4000))]
        if self.name == "fish":
            return [("silhouette", design.body_outline(frame, n=4000))]
        return [(feature.label.split(":")[0] if feature.label.startswith("silhouette") else feature.label, _dense(xy))
                for feature, (xy, _) in zip(design.drawn_features(frame), design.ink_lines(frame))]


SHOTS = {
    "ball": Shot("ball", "/Graph/Render", None, ("silhouette:0",), (1,)),
    "carpet": Shot("carpet", "/Graph/Render", None,
                   ("silhouette:0", "silhouette:1", "border:u0:0", "border:u0:1", "border:u1:0", "border:u1:1",
                    "border:v0:0", "border:v1:0"), (1, 4, 7, 10, 12)),
    "fish": Shot("fish", "/Graph/Body/Render", "/Graph/Body/Warp", ("silhouette:0",), (1,)),
}


def _dense(xy: np.ndarray, step: float = 0.25) -> np.ndarray:
    """Points along a polyline at most ``step`` px apart."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.linspace(0.0, s[-1], max(int(s[-1] / step), 2))
    return np.stack([np.interp(at, s, xy[:, 0]), np.interp(at, s, xy[:, 1])], axis=1)


def bare_copy(name: str, dest: Path) -> Path:
    """A copy of sample shot ``name`` with no strokes and no pairs (every scope kept, empty)."""
    from pxr import Usd

    from celtex.graph.schema import register_schema_plugin

    register_schema_plugin()  # before USD's schema registry is first used
    shot = copy_sample_shot(name, dest)
    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    for scope in ("/Markers/Strokes", "/Markers/Pairs"):
        for prim in list(stage.GetPrimAtPath(scope).GetAllChildren()):
            _remove_pairs_and_strokes(stage, prim)
    stage.GetRootLayer().Save()
    return shot


def keyed_copy(spec: Shot, dest: Path) -> Path:
    """A copy of the sample shot with the artist's strokes and pairs on its key frames only
    (every other frame's stroke points removed, its pairs switched off there): what a user
    has after drawing or correcting the keys."""
    from pxr import Usd, UsdGeom

    from celtex.graph.schema import register_schema_plugin
    from celtex.nodes import markers_layer as ml

    register_schema_plugin()
    shot = copy_sample_shot(spec.name, dest)
    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    frames = list(load_shot_frames(shot))
    for prim in stage.Traverse():
        for f in frames:
            if f in spec.keys:
                continue
            if prim.IsA(UsdGeom.BasisCurves) and str(prim.GetPath()).startswith("/Markers/Strokes/"):
                ml.set_stroke_points(UsdGeom.BasisCurves(prim), f, [])
            elif prim.GetAttribute("celtex:model"):
                ml.set_pair_active(prim, f, False, frames)
    stage.GetRootLayer().Save()
    return shot


def load_shot_frames(shot: Path) -> range:
    from celtex.graph.shot import load_shot

    return load_shot(shot, node_checks=False).frames


def _remove_pairs_and_strokes(stage, prim) -> None:
    """Remove the strokes and pairs under ``prim`` (a layer's pairs scope such as the fish's
    /Markers/Pairs/Body stays, emptied)."""
    if prim.GetAttribute("celtex:model") or prim.GetTypeName() == "BasisCurves":
        stage.RemovePrim(prim.GetPath())
        return
    for child in list(prim.GetAllChildren()):
        _remove_pairs_and_strokes(stage, child)


def rebuild(spec: Shot, shot_path: Path, way: str, cache) -> list[str]:
    """Run auto (and carry) on the bare copy; the lines they said."""
    from celtex.graph.shot import load_shot
    from celtex.nodes.markers_auto import auto_markers
    from celtex.nodes.markers_carry import carry_markers

    lines: list[str] = []
    shot = load_shot(shot_path, node_checks=False)
    frames = list(shot.frames)
    keys = frames if way == "auto" else [k for k in spec.keys if k in frames]
    if way != "hand keys+carry":
        auto_markers(shot, cache, keys, select=spec.select, warp=spec.warp, say=lines.append)
    for key in keys if way != "auto" else []:
        nearest = [f for f in frames if f not in keys and min(keys, key=lambda k: (abs(k - f), k)) == key]
        if nearest:
            carry_markers(load_shot(shot_path, node_checks=False), cache, key, nearest, warp=spec.warp,
                          say=lines.append)
    return lines


def _unpaired(lines: list[str], frame: int) -> int:
    """The chosen model markers of a frame that auto could not pair or carry could not carry."""
    head = f"frame {frame}:"
    return sum(1 for line in lines if line.startswith(head + " ") and
               ("skipped, " in line or "not carried from" in line)
               and "authored by hand" not in line and "no model marker" not in line)


def measure(spec: Shot, shot_path: Path, frame: int, lines: list[str], cache) -> tuple[float, float, int, int, int]:
    """(edge mean px, edge p95 px, strokes off, markers unpaired, strokes on a wrong line) on one frame."""
    from pxr import Usd

    from celtex.graph.evaluate import pull
    from celtex.graph.shot import load_shot
    from celtex.nodes import markers_layer as ml
    from celtex.nodes.imageio import read_image
    from celtex.nodes.markers_auto import _warps
    from celtex.nodes.node_io import open_layer_stage

    shot = load_shot(shot_path, node_checks=False)
    (w, *_) = _warps(shot, spec.warp)
    entries, _ = pull(shot, frame, cache, [spec.render, w.trace_node])
    traces = ml.read_traces(open_layer_stage(entries[w.trace_node].files["traces"]))
    edge = alpha_edge(read_image(entries[spec.render].files["beauty"]).channel("A"))
    ink = spec.lines(frame)
    design = cKDTree(np.concatenate([xy for _, xy in ink]))
    d = design.query(edge)[0]
    pairs = ml.read_pairs(Usd.Stage.Open(str(shot_path.parent / "markers.usda")), w.pairs, frame)
    drawn = [_dense(np.concatenate([xy, xy[:1]]) if closed else xy) for p in pairs
             for xy, closed in [traces[p.drawing]]]
    off = wrong = 0
    if drawn:
        owner = np.concatenate([np.full(len(xy), i) for i, xy in enumerate(drawn)])
        near, which = cKDTree(np.concatenate(drawn)).query(edge)
        contour = cKDTree(edge)
        for i, (pair, xy) in enumerate(zip(pairs, drawn)):
            label = pair.model.rsplit(":", 1)[0] if pair.model.rsplit(":", 1)[-1].isdigit() else pair.model
            own = [xy for name, xy in ink if name == label]
            on_its_line = bool(own) and cKDTree(np.concatenate(own)).query(xy)[0].mean() <= OFF
            runs_along = np.mean(contour.query(xy)[0] <= ALONG) >= RUNS_ALONG
            mine = (owner[which] == i) & (near <= ALONG)
            stretch = d[mine] if runs_along and mine.any() else design.query(xy)[0]
            off += int(stretch.mean() > OFF)
            wrong += int(not on_its_line)
    return float(d.mean()), float(np.percentile(d, 95)), off, _unpaired(lines, frame), wrong


def main() -> None:
    from celtex.graph.cache import Cache
    from celtex.graph.shot import load_shot

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shots", default="ball,carpet,fish")
    parser.add_argument("--ways", default="auto,auto+carry,hand keys+carry")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cache = Cache(Path(tmp) / "cache")
        for name in args.shots.split(","):
            spec = SHOTS[name]
            for way in args.ways.split(","):
                dest = Path(tmp) / f"{name}-{way.replace(' ', '-')}"
                shot = keyed_copy(spec, dest) if way == "hand keys+carry" else bare_copy(name, dest)
                lines = rebuild(spec, shot, way, cache)
                frames = list(load_shot(shot, node_checks=False).frames)
                rows = [measure(spec, shot, f, lines, cache) for f in frames]
                edges = np.array([r[:2] for r in rows])
                touch = [r[2] + r[3] for r in rows]
                print(f"{name}, {way} (keys {','.join(map(str, spec.keys)) if way != 'auto' else 'every frame'}"
                      + (f"; select {','.join(spec.select)})" if way != "hand keys+carry" else ")"))
                print(f"  {'frame':>5} {'edge mean px':>12} {'edge p95 px':>11} {'touch':>5} {'off':>4} {'unpaired':>8} "
                      f"{'wrong line':>10}")
                for frame, (mean, p95, off, unpaired, wrong) in zip(frames, rows):
                    print(f"  {frame:>5} {mean:>12.2f} {p95:>11.2f} {off + unpaired:>5} {off:>4} {unpaired:>8} {wrong:>10}")
                print(f"  {'all':>5} {edges[:, 0].mean():>12.2f} {edges[:, 1].max():>11.2f} {sum(touch):>5} "
                      f"{sum(r[2] for r in rows):>4} {sum(r[3] for r in rows):>8} {sum(r[4] for r in rows):>10}   "
                      f"(edge mean: worst frame {edges[:, 0].max():.2f} px; touch: most on a frame {max(touch)})",
                      flush=True)


if __name__ == "__main__":
    main()
