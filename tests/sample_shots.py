"""Helpers for tests that render the sample shots: a private copy, the shot's own design,
and the measures that hold a render to that design."""

import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from celtex.graph.new_shot import copy_shot

SAMPLE_SHOTS = Path(__file__).resolve().parent.parent / "sample_shots"


def copy_sample_shot(name: str, dest: Path) -> Path:
    """A copy of ``sample_shots/<name>`` in ``dest``, composing like the original; its shot layer."""
    return copy_shot(SAMPLE_SHOTS / name / "shot.usda", dest / name)


def clear_markers(shot: Path) -> Path:
    """Remove every stroke and pair from a shot copy's markers.usda (a shot as a user starts
    it); the shot layer."""
    from pxr import Usd

    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    for scope in ("/Markers/Strokes", "/Markers/Pairs"):
        for child in stage.GetPrimAtPath(scope).GetChildren():
            stage.RemovePrim(child.GetPath())
    stage.GetRootLayer().Save()
    return shot


def load_design(name: str):
    """The shot's ``make_shot.py`` (its designed drawings are the tests' independent truth),
    loaded under its own module name so several shots' designs can be used side by side."""
    spec = importlib.util.spec_from_file_location(f"{name}_make_shot", SAMPLE_SHOTS / name / "make_shot.py")
    module = sys.modules[spec.name] = importlib.util.module_from_spec(spec)  # dataclasses look it up
    spec.loader.exec_module(module)
    return module


def add_output(shot: Path, name: str, source: str, path: str) -> None:
    """Author one more terminal output in a shot copy's layer (a ``CeltexOutput`` under its
    ``CeltexShot``): ``source`` a node output like ``/Graph/Render.outputs:beauty``, ``path``
    relative to the shot, with ``####``. A render then writes that output of every frame
    where the test can find it by frame."""
    from pxr import Sdf, Usd

    stage = Usd.Stage.Open(str(shot))
    (shot_prim,) = [p for p in stage.Traverse() if p.GetTypeName() == "CeltexShot"]
    stage.SetEditTarget(stage.GetRootLayer())
    out = stage.DefinePrim(shot_prim.GetPath().AppendChild(name), "CeltexOutput")
    out.CreateAttribute("path", Sdf.ValueTypeNames.String, variability=Sdf.VariabilityUniform).Set(path)
    out.CreateRelationship("source").SetTargets([Sdf.Path(source)])
    stage.GetRootLayer().Save()


def alpha_edge(alpha: np.ndarray) -> np.ndarray:
    """Image-space points where alpha crosses 0.5 between 4-neighbours (linear interpolation;
    a pixel at exactly 0.5 is on the contour, counted once, from its side below 0.5)."""
    points = []
    for axis in (0, 1):
        a0 = alpha[:-1, :] if axis == 0 else alpha[:, :-1]
        a1 = alpha[1:, :] if axis == 0 else alpha[:, 1:]
        rows, cols = np.nonzero((a0 < 0.5) != (a1 < 0.5))
        t = (0.5 - a0[rows, cols]) / (a1[rows, cols] - a0[rows, cols])
        x = cols + 0.5 + (t if axis == 1 else 0)
        y = rows + 0.5 + (t if axis == 0 else 0)
        points.append(np.stack([x, y], axis=1))
    return np.concatenate(points)


@dataclass(frozen=True)
class Distances:
    """Nearest distances (px) from each point of one curve to another: mean, 95th percentile
    and largest. The mean alone lets a tenth of a curve lie far off; p95 and max do not."""

    mean: float
    p95: float
    max: float

    @classmethod
    def of(cls, points: np.ndarray, to: np.ndarray) -> "Distances":
        d = cKDTree(to).query(points)[0]
        return cls(float(d.mean()), float(np.percentile(d, 95)), float(d.max()))

    def within(self, mean: float, p95: float, largest: float) -> bool:
        return self.mean < mean and self.p95 < p95 and self.max < largest

    def __str__(self) -> str:
        return f"mean {self.mean:.2f} p95 {self.p95:.2f} max {self.max:.2f}"


def inside(outline: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) mask of the pixels whose centres a closed outline (n, 2), densely sampled
    (under a pixel apart), encloses, to within a pixel at the outline itself."""
    ring = np.zeros(shape, bool)
    cols, rows = np.floor(outline).astype(int).T
    keep = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    ring[rows[keep], cols[keep]] = True
    return ndimage.binary_fill_holes(ndimage.binary_dilation(ring))


def away_from(mask: np.ndarray, pixels: float) -> np.ndarray:
    """The pixels more than ``pixels`` from every pixel of ``mask``."""
    return ndimage.distance_transform_edt(~mask) > pixels
