"""The fit never fails a whole marker for a local kink, and says where it smoothed one (§4.2).

The case from real line art: a traced fender of 1161 pixels with a 3-px out-and-back spike
(where a stroke point sat on a sharp corner) made the drawing fit fail the frame with
"cannot fit 1161 points within 1.0 px with up to 580 control points (largest deviation
2.97 px, companions along the curve [] px rms)". The chains here are pixel centres along an
analytic ellipse, so the curve's distance to the true line is known exactly.
"""

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, Vt
from scipy.spatial import cKDTree

from celtex.graph.errors import BadInput
from celtex.nodes import bspline
from celtex.nodes.fit import FitError, FitNode, fit_points, fit_trace
from celtex.nodes.node_io import open_layer_stage
from celtex.nodes.markers_layer import TRACES_ROOT

CENTRE, AXES = np.array([300.0, 260.0]), np.array([230.0, 170.0])


def _ellipse(t: np.ndarray) -> np.ndarray:
    return CENTRE + AXES * np.stack([np.cos(t), np.sin(t)], axis=1)


def _pixel_chain(points: np.ndarray) -> np.ndarray:
    """The 8-connected run of pixel centres a trace gives along a dense polyline."""
    cells = np.floor(points).astype(int)
    chain = [cells[0]]
    for cell in cells[1:]:
        while np.abs(cell - chain[-1]).max() > 1:
            chain.append(chain[-1] + np.sign(cell - chain[-1]))
        if (cell != chain[-1]).any():
            chain.append(cell)
    return np.array(chain) + 0.5


def _fender_with_spike(spike_at: int = 700, height: int = 3, length: int = 1161) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A ``length``-pixel open trace along the ellipse with an out-and-back spike of ``height`` px at
    chain index ``spike_at``; returns (chain, the spike's tip, the clean chain)."""
    clean = _pixel_chain(_ellipse(np.linspace(0.2, 2 * np.pi - 0.3, 40000)))[:length - 2 * height]
    before, after = clean[spike_at - 1], clean[spike_at + 1]
    normal = np.array([after[1] - before[1], before[0] - after[0]])
    normal = np.round(normal / np.abs(normal).max())  # a pixel step across the line
    out = [clean[spike_at] + k * normal for k in range(1, height + 1)]
    chain = np.vstack([clean[:spike_at + 1], out, out[-2::-1], clean[spike_at:]])
    return chain, clean[spike_at] + height * normal, clean


def test_the_issue_case_fits_with_the_spike_smoothed_over_and_reported() -> None:
    chain, tip, clean = _fender_with_spike()
    assert len(chain) == 1161
    with pytest.raises(FitError):  # the search alone cannot meet 1 px there, at any count
        fit_points(chain, relax_kinks=False)
    fit = fit_points(chain)
    reference = fit_points(clean)
    # what the line without the spike needs (12 and 13 control points measured)
    assert len(fit.ctrl) <= len(reference.ctrl) + 2
    (kink,) = fit.kinks
    assert np.linalg.norm(np.subtract(kink.where, tip)) < 1.5  # 0 measured: the spike's tip
    height = np.linalg.norm(tip - clean[700])  # 4.24 px: three diagonal steps
    assert abs(kink.deviation - height) < 0.5  # 3.84 measured: the curve passes by the spike's base
    first, last = kink.points
    assert last - first + 1 <= 14  # 11 measured: the spike's 6 points and a knot span round them
    # Everywhere else the bound holds, against the true line too.
    samples = bspline.evaluate(fit.ctrl, np.linspace(0, 1, 20000))
    away = np.r_[0:first, last + 1:len(chain)]
    assert cKDTree(samples).query(chain[away])[0].max() <= 1.0  # 0.98 measured
    exact = _ellipse(np.linspace(0.2, 2 * np.pi - 0.3, 40000))
    truth = cKDTree(exact).query(samples[200:-200])[0]  # less the chain's cut-off end
    assert truth.mean() < 0.15 and truth.max() < 0.6  # 0.09 / 0.44 measured


def test_a_kink_is_reported_through_on_kink_with_place_and_words() -> None:
    chain, tip, _ = _fender_with_spike(spike_at=300, height=4)
    kinks = []
    fit_trace(chain, on_kink=kinks.append)
    (kink,) = kinks
    text = kink.describe(1.0)
    x, y = tip
    assert f"near x={x:.0f}, y={y:.0f}" in text and "smoothed over" in text
    assert f"passes {kink.deviation:.1f} px from the line" in text and 3.5 < kink.deviation < 4.5


def test_a_failure_names_the_place_and_never_empty_companions() -> None:
    chain, tip, _ = _fender_with_spike()
    with pytest.raises(FitError) as caught:
        fit_points(chain, relax_kinks=False)
    message = str(caught.value)
    assert "companions" not in message and "[]" not in message
    x, y = caught.value.where
    assert np.hypot(x - tip[0], y - tip[1]) < 1.5 and f"near x={x:.0f}, y={y:.0f}" in message
    # Rough everywhere: not a local kink, so it still fails, saying how much and where.
    rng = np.random.default_rng(1)
    noisy = np.stack([np.arange(200.0), 100 + rng.normal(scale=6, size=200)], axis=1)
    with pytest.raises(FitError, match=r"cannot fit a curve within 1 px: .* more than 10% of them, e.g. near x=\d+"):
        fit_points(noisy)


def test_a_closed_trace_with_a_spike_across_its_start_fits() -> None:
    loop = _pixel_chain(_ellipse(np.linspace(0.0, 2 * np.pi, 40000)))[:-1]
    start = loop[0]
    normal = np.array([1.0, 0.0])  # the loop starts at its rightmost point: out to the right
    chain = np.vstack([[start + k * normal for k in (1, 2, 3, 2, 1)], loop])
    fit = fit_points(chain, closed=True)
    (kink,) = fit.kinks
    assert np.linalg.norm(np.subtract(kink.where, start + 3 * normal)) < 1.5
    assert fit.max_error <= 1.0


class _Context:
    """What the engine hands the fit node's compute, for one frame."""

    node_path, frame = "/Graph/FitDrawing", 1.0

    def __init__(self, traces: Path, out: Path):
        self.inputs, self._out, self.messages = {"chains": [traces]}, out, []
        self.params = {p.name: p.default for p in FitNode.params}

    def output(self, name: str) -> Path:
        return self._out / f"{name}.usda"

    def warn(self, text: str, where=None, subject=None) -> None:
        assert where is not None and len(where) == 2  # every warning says where, in image space
        self.messages.append(f"stroke {subject!r}: {text}")


def _traces_layer(path: Path, traces: dict[str, np.ndarray]) -> Path:
    """A trace node's output layer (one linear BasisCurves per stroke under /Traces)."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Scope.Define(stage, TRACES_ROOT)
    for name, chain in traces.items():
        curve = UsdGeom.BasisCurves.Define(stage, f"{TRACES_ROOT}/{name}")
        curve.CreateTypeAttr("linear")
        curve.CreateWrapAttr("nonperiodic")
        curve.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(float(x), float(y), 0.0) for x, y in chain]))
        curve.CreateCurveVertexCountsAttr(Vt.IntArray([len(chain)]))
    stage.GetRootLayer().Save()
    return path


def test_fit_node_fits_a_spiked_trace_and_logs_the_stroke_and_place(tmp_path: Path) -> None:
    chain, tip, _ = _fender_with_spike()
    ctx = _Context(_traces_layer(tmp_path / "traces.usda", {"fender": chain}), tmp_path)
    FitNode().compute(ctx)
    stage = open_layer_stage(tmp_path / "markers.usda")
    assert len(stage.GetPrimAtPath("/Markers").GetChildren()) == 1
    (message,) = ctx.messages
    assert message.startswith("stroke 'fender': a kink near ") and f"x={tip[0]:.0f}, y={tip[1]:.0f}" in message


def test_fit_node_failure_names_the_stroke_and_the_place(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    scribble = np.stack([np.arange(100.0, 300.0), 100 + rng.normal(scale=6, size=200)], axis=1)
    ctx = _Context(_traces_layer(tmp_path / "traces.usda", {"hair": scribble}), tmp_path)
    with pytest.raises(BadInput, match=r"cannot fit the trace of stroke 'hair': cannot fit a curve within 1 px.* near x=\d+"):
        FitNode().compute(ctx)


def test_a_kink_leaves_out_one_knot_span_either_side_and_no_more() -> None:
    """1160 points, the search's largest count 580: a knot span is 2 points, so the spike's
    points beyond the bound and 2 points either side are left out (3 a side would be a
    span and a half)."""
    chain, tip, _ = _fender_with_spike(length=1160)  # an even count: exactly 2 points per knot span
    assert len(chain) == 1160
    (kink,) = fit_points(chain).kinks
    assert kink.points == (701, 708)  # measured: 8 points, the spike's 4 beyond 1 px and 2 a side
    assert np.linalg.norm(np.subtract(kink.where, tip)) < 1.5
    # as many control points as points allowed: a knot span is 1 point, but at least 2 go either side
    chain, _, _ = _fender_with_spike()
    (kink,) = fit_points(chain, max_control_points=len(chain)).kinks
    assert kink.points == (701, 709)  # measured (1 a side would leave out (702, 704) and (706, 708))


def test_a_rough_stretch_over_a_tenth_of_the_line_fails_saying_where() -> None:
    """A fifth of a clean line made rough (3 px noise): no local kink, the fit fails rather
    than leave out so much, at a point of the rough stretch."""
    clean = _pixel_chain(_ellipse(np.linspace(0.2, 2 * np.pi - 0.3, 40000)))
    a, b = int(0.4 * len(clean)), int(0.6 * len(clean))
    rough = clean.copy()
    rough[a:b] += np.random.default_rng(2).normal(scale=3.0, size=(b - a, 2))
    with pytest.raises(FitError, match=r"within 1 px: it stays up to \d+\.\d px away along more than 10% of them") as caught:
        fit_points(rough)
    x, y = caught.value.where
    assert cKDTree(rough[a:b]).query((x, y))[0] < 1e-9  # measured 0: one of its points
    assert f"e.g. near x={x:.0f}, y={y:.0f} (too rough to fit" in str(caught.value)


def test_a_tall_narrow_spike_is_cut_back_over_several_rounds_and_the_rest_still_fits() -> None:
    """A spike 36 px tall and 2 px wide: each round leaves out the points beyond the bound,
    the refit then overshoots the cut's edges, and it takes four rounds (measured) before
    the rest holds; one kink, at the spike's tip."""
    clean = _pixel_chain(_ellipse(np.linspace(0.2, 2 * np.pi - 0.3, 40000)))[:1000]
    at = 500
    tangent = clean[at + 1] - clean[at - 1]
    tangent /= np.linalg.norm(tangent)
    normal = np.array([tangent[1], -tangent[0]])
    k = np.linspace(0.0, 36.0, 72)[:, None]
    tent = np.vstack([clean[at] + k / 36 * tangent + k * normal, clean[at] + (2 - k[::-1] / 36) * tangent + k[::-1] * normal])
    chain = np.vstack([clean[:at], _pixel_chain(tent), clean[at + 3:]])
    fit = fit_points(chain)
    (kink,) = fit.kinks
    assert np.linalg.norm(np.subtract(kink.where, clean[at] + tangent + 36 * normal)) < 1.5  # measured 0: the tip
    first, last = kink.points
    samples = bspline.evaluate(fit.ctrl, np.linspace(0, 1, 20000))
    assert cKDTree(samples).query(chain[np.r_[0:first, last + 1:len(chain)]])[0].max() <= 1.0  # measured 0.67
