"""A whole sample shot through the ``celtex`` command: cold, warm and after a one-stroke edit.

    .venv/bin/python bench/shot.py --workers 2 [--scheduler dask] [--repeats 3]

Each repeat copies sample_shots/ball to a fresh temporary folder (its standard graph is the
search path @celtex/standard_graph.usda@, found wherever celtex is) and times, as wall-clock
seconds of the ``celtex render`` process:

- cold: every frame with an empty cache;
- warm: the same again, nothing changed (every task found in the cache);
- edit: after moving the outline stroke of frame 2 one pixel right (only that frame's
  trace, fit, warp, render and composite recompute).

Frames per second is the shot's frame count over the cold time. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from pxr import Gf, Usd, UsdGeom
from timing import emit, spread, timed

from celtex.graph.new_shot import copy_shot

ROOT = Path(__file__).resolve().parent.parent
BALL = ROOT / "sample_shots" / "ball"
CELTEX = Path(sys.executable).with_name("celtex")


def edit_one_stroke(shot: Path, frame: int = 2) -> None:
    """Move every point of the outline stroke on ``frame`` one pixel right."""
    markers = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    points = UsdGeom.BasisCurves.Get(markers, "/Markers/Strokes/outline").GetPointsAttr()
    points.Set([Gf.Vec3f(p[0] + 1.0, p[1], 0.0) for p in points.Get(frame)], frame)
    markers.GetRootLayer().Save()


def frame_count(shot: Path) -> int:
    stage = Usd.Stage.Open(str(shot))
    return int(stage.GetEndTimeCode() - stage.GetStartTimeCode()) + 1


def render(shot: Path, extra: list[str]) -> float:
    """Wall-clock seconds of one ``celtex render`` of the shot; fails loudly if it fails."""
    seconds, done = timed(lambda: subprocess.run([str(CELTEX), "render", str(shot), "--quiet", *extra],
                                                 capture_output=True, text=True))
    if done.returncode != 0:
        raise SystemExit(f"celtex render {' '.join(extra)} failed ({done.returncode}):\n{done.stderr}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--scheduler", help="passed to celtex render --scheduler when given")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    extra = ["--workers", str(args.workers)] + (["--scheduler", args.scheduler] if args.scheduler else [])
    times = {"cold": [], "warm": [], "edit": []}
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="celtex-bench-") as tmp:
            shot = copy_shot(BALL / "shot.usda", Path(tmp) / "ball")
            frames = frame_count(shot)
            times["cold"].append(render(shot, extra))
            times["warm"].append(render(shot, extra))
            edit_one_stroke(shot)
            times["edit"].append(render(shot, extra))
    result = {name: spread(values) for name, values in times.items()}
    emit({"workers": args.workers, "scheduler": args.scheduler or "local", "frames": frames, **result,
          "fps": frames / result["cold"]["median"]})


if __name__ == "__main__":
    main()
