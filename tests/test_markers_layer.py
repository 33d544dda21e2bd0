"""The markers layer's USD form, checked against USD written independently of celtex.

Every prim kind (stroke, pair, trace, chain, model and drawing marker, and the §6.3 st
curves) is written here by hand, as schemas/files/markers.md and warp.md describe it, and
must read back as the values written; what celtex authors must be the same opinions, spec for
spec (type, variability, default, time samples, interpolation). The NURBS written are
evaluated by a plain de Boor recursion over the file's own knots and points — an
implementation independent of scipy's — and must equal the in-memory marker.
"""

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

from celtex.graph.errors import BadInput
from celtex.nodes.curves import Chain, MarkerCurve
from celtex.nodes.markers_layer import (
    MARKERS_ROOT, border_aliases, define_pair, define_stroke, model_selectors, new_trace_layer, read_chain_layer, read_chains,
    read_curve_points, read_marker_layer, read_markers, read_pairs, read_strokes, read_traces,
    read_unsnapped_segments, select_model_marker, set_stroke_points, write_chain_layer, write_chains,
    write_marker_layer, write_markers, write_trace,
)


def de_boor(knots: np.ndarray, points: np.ndarray, t: float, degree: int = 3) -> np.ndarray:
    """Textbook de Boor evaluation of a B-spline at ``t`` (clamped to the knot domain)."""
    n = len(points)
    lo, hi = knots[degree], knots[n]
    t = min(max(t, lo), hi)
    k = int(np.searchsorted(knots, t, side="right") - 1)
    k = min(max(k, degree), n - 1)
    d = [points[j + k - degree].astype(np.float64) for j in range(degree + 1)]
    for r in range(1, degree + 1):
        for j in range(degree, r - 1, -1):
            left = knots[j + k - degree]
            right = knots[j + 1 + k - r]
            alpha = (t - left) / (right - left)
            d[j] = (1.0 - alpha) * d[j - 1] + alpha * d[j]
    return d[degree]


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def _marker(rng, k, closed, **kw):
    return MarkerCurve(label="silhouette", closed=closed, xy=rng.uniform(0, 500, (k, 2)),
                       st=rng.uniform(0, 1, (k, 2)), P=rng.normal(size=(k, 3)), texture_id=1, **kw)


def _stage(text: str):
    layer = Sdf.Layer.CreateAnonymous(".usda")
    assert layer.ImportFromString(text)
    return Usd.Stage.Open(layer)


def _plain(value):
    """A USD value as plain Python (arrays as nested lists) for comparison."""
    if hasattr(value, "__len__") and not isinstance(value, str):
        return np.asarray(value, dtype=object if len(value) == 0 else None).tolist()
    return value


def authored(layer, prim_path: str) -> dict:
    """Every opinion a layer holds on a prim: per property its type, variability, custom flag,
    default, time samples and interpolation (relationships: their targets)."""
    spec = layer.GetPrimAtPath(prim_path)
    out = {"": (spec.typeName, spec.specifier)}
    for prop in spec.properties:
        if isinstance(prop, Sdf.AttributeSpec):
            samples = {t: _plain(layer.QueryTimeSample(prop.path, t)) for t in layer.ListTimeSamplesForPath(prop.path)}
            out[prop.name] = (str(prop.typeName), prop.variability, prop.custom, _plain(prop.default), samples,
                              prop.GetInfo("interpolation") if prop.HasInfo("interpolation") else None)
        else:
            out[prop.name] = (prop.custom, [str(p) for p in prop.targetPathList.explicitItems])
    return out


STROKES = """#usda 1.0
def Scope "Markers"
{
    def "Strokes"
    {
        def BasisCurves "outline"
        {
            int[] curveVertexCounts.timeSamples = { 1: [3], 2: [3] }
            point3f[] points.timeSamples = {
                1: [(10.5, 20, 0), (30, 20, 0), (20, 40.25, 0)],
                2: [(11.5, 20, 0), (31, 20, 0), (21, 40.25, 0)],
            }
            uniform token type = "linear"
            uniform token wrap = "periodic"
        }
        def BasisCurves "fin"
        {
            int[] curveVertexCounts.timeSamples = { 1: [2], 2: [] }
            point3f[] points.timeSamples = { 1: [(1, 2, 0), (3, 4, 0)], 2: [] }
            uniform token type = "linear"
            uniform token wrap = "nonperiodic"
        }
        def Xform "not_a_stroke"
        {
        }
    }
}
"""


def test_strokes_read_from_hand_written_usda_and_authored_alike():
    hand = _stage(STROKES)
    one = read_strokes(hand, "/Markers/Strokes", 1)
    assert sorted(one) == ["fin", "outline"]
    np.testing.assert_array_equal(one["outline"][0], [[10.5, 20], [30, 20], [20, 40.25]])
    assert one["outline"][1] is True and one["fin"][1] is False
    two = read_strokes(hand, "/Markers/Strokes", 2)
    assert list(two) == ["outline"]  # no points on frame 2: no stroke there
    np.testing.assert_array_equal(two["outline"][0][:, 0], [11.5, 31, 21])

    made = Usd.Stage.CreateInMemory()
    made.DefinePrim("/Markers", "Scope")
    made.DefinePrim("/Markers/Strokes")
    outline = define_stroke(made, "/Markers/Strokes/outline", closed=True)
    fin = define_stroke(made, "/Markers/Strokes/fin", closed=False)
    set_stroke_points(outline, 1, [(10.5, 20), (30, 20), (20, 40.25)])
    set_stroke_points(outline, 2, [(11.5, 20), (31, 20), (21, 40.25)])
    set_stroke_points(fin, 1, [(1, 2), (3, 4)])
    set_stroke_points(fin, 2, [])
    for name in ("outline", "fin"):
        path = f"/Markers/Strokes/{name}"
        assert authored(made.GetRootLayer(), path) == authored(hand.GetRootLayer(), path)


def test_strokes_with_nan_points_or_no_scope_are_refused_naming_the_prim():
    bad = _stage(STROKES.replace("(30, 20, 0), (20, 40.25, 0)],\n                2:", "(nan, 20, 0), (20, 40.25, 0)],\n                2:"))
    with pytest.raises(BadInput, match="/Markers/Strokes/outline has NaN"):
        read_strokes(bad, "/Markers/Strokes", 1)
    with pytest.raises(BadInput, match="strokes prim /Markers/Nothing does not exist"):
        read_strokes(bad, "/Markers/Nothing", 1)


PAIRS = """#usda 1.0
def Scope "Markers"
{
    def "Pairs"
    {
        def "outline"
        {
            custom rel celtex:drawing = </Markers/Strokes/outline>
            custom string celtex:model = "silhouette:0"
            custom float celtex:weight = 2
        }
        def "edge"
        {
            custom bool celtex:active.timeSamples = { 1: 1, 2: 0 }
            custom rel celtex:drawing = </Markers/Strokes/edge>
            custom string celtex:model.timeSamples = { 1: "border:u0", 2: "border:u0:1" }
            custom float celtex:weight = 1
        }
        def Scope "curves"
        {
        }
    }
}
"""


def test_pairs_read_from_hand_written_usda_and_authored_alike():
    hand = _stage(PAIRS)
    one = read_pairs(hand, "/Markers/Pairs", 1)
    assert [(p.name, p.model, p.drawing, p.weight, p.path, p.drawing_path) for p in one] == [
        ("outline", "silhouette:0", "outline", 2.0, "/Markers/Pairs/outline", "/Markers/Strokes/outline"),
        ("edge", "border:u0", "edge", 1.0, "/Markers/Pairs/edge", "/Markers/Strokes/edge"),
    ]
    assert [p.name for p in read_pairs(hand, "/Markers/Pairs", 2)] == ["outline"]  # edge inactive there

    made = Usd.Stage.CreateInMemory()
    made.DefinePrim("/Markers", "Scope")
    made.DefinePrim("/Markers/Pairs")
    define_pair(made, "/Markers/Pairs/outline", model="silhouette:0", drawing="/Markers/Strokes/outline", weight=2)
    assert authored(made.GetRootLayer(), "/Markers/Pairs/outline") == authored(hand.GetRootLayer(), "/Markers/Pairs/outline")


PARTIAL = """#usda 1.0
def Scope "Markers"
{
    def "Pairs"
    {
        def "side"
        {
            custom rel celtex:drawing = </Markers/Strokes/side>
            custom string celtex:model = "border:u0"
            custom float2 celtex:modelRange.timeSamples = { 1: (0, 0.3), 2: (0.25, 0.75) }
            custom bool celtex:reverse = 1
            custom float celtex:weight = 1
        }
    }
}
"""


def test_a_pair_s_direction_and_stretch_read_from_hand_written_usda_and_authored_alike():
    hand = _stage(PARTIAL)
    (one,), (two,) = read_pairs(hand, "/Markers/Pairs", 1), read_pairs(hand, "/Markers/Pairs", 2)
    assert (one.reverse, one.model_range, two.model_range) == (True, pytest.approx((0.0, 0.3)), (0.25, 0.75))
    made = Usd.Stage.CreateInMemory()
    made.DefinePrim("/Markers/Pairs")
    define_pair(made, "/Markers/Pairs/side", model="border:u0", drawing="/Markers/Strokes/side", reverse=True,
                model_range=(0.25, 0.75))
    (back,) = read_pairs(made, "/Markers/Pairs", 1)
    assert (back.reverse, back.model_range) == (True, (0.25, 0.75))
    (plain,) = read_pairs(_stage(PAIRS), "/Markers/Pairs", 2)
    assert (plain.reverse, plain.model_range) == (None, None)  # not authored: found from the stroke's ends


def test_a_bad_model_range_is_refused_naming_pair_and_frame():
    from celtex.nodes.markers_layer import pair_problems

    stage = _stage(PARTIAL.replace("2: (0.25, 0.75)", "2: (0.8, 0.2)"))
    with pytest.raises(BadInput, match=r"marker pair /Markers/Pairs/side on frame 2: celtex:modelRange must be "
                                       r"\(lo, hi\) with 0 <= lo < hi <= 1"):
        read_pairs(stage, "/Markers/Pairs", 2)
    assert read_pairs(stage, "/Markers/Pairs", 1)  # frame 1's range is good
    (problem,) = [p for p in pair_problems(stage, "/Markers/Pairs", "/Graph/Warp.inputs:pairs") if "modelRange" in p]
    assert problem.startswith("marker pair /Markers/Pairs/side.celtex:modelRange must be") and "(0.8, 0.2)" in problem
    with pytest.raises(ValueError, match="celtex:modelRange must be"):
        define_pair(Usd.Stage.CreateInMemory(), "/P/x", model="border:u0", drawing="/S/x", model_range=(0.5, 1.5))


def test_a_pair_without_its_drawing_is_refused_naming_the_prim():
    stage = _stage(PAIRS.replace("custom rel celtex:drawing = </Markers/Strokes/outline>", ""))
    with pytest.raises(BadInput, match="marker pair /Markers/Pairs/outline needs celtex:model"):
        read_pairs(stage, "/Markers/Pairs", 1)


TRACES = """#usda 1.0
def Scope "Traces"
{
    def BasisCurves "outline"
    {
        custom int[] celtex:unsnappedSegments = [2]
        int[] curveVertexCounts = [3]
        point3f[] points = [(10.5, 20.5, 0), (11.5, 20.5, 0), (12.5, 21.5, 0)]
        uniform token type = "linear"
        uniform token wrap = "periodic"
    }
    def BasisCurves "fin"
    {
        custom int[] celtex:unsnappedSegments = []
        int[] curveVertexCounts = [2]
        point3f[] points = [(1.5, 2.5, 0), (2.5, 2.5, 0)]
        uniform token type = "linear"
        uniform token wrap = "nonperiodic"
    }
}
"""


def test_traces_read_from_hand_written_usda_and_written_alike(tmp_path):
    hand = _stage(TRACES)
    traces = read_traces(hand)
    assert list(traces) == ["outline", "fin"]
    np.testing.assert_array_equal(traces["outline"][0], [[10.5, 20.5], [11.5, 20.5], [12.5, 21.5]])
    assert traces["outline"][1] is True and traces["fin"][1] is False
    assert read_unsnapped_segments(hand) == {"outline": (2,), "fin": ()}

    made = new_trace_layer(tmp_path / "traces.usda")
    write_trace(made, "outline", np.array([[10.5, 20.5], [11.5, 20.5], [12.5, 21.5]]), closed=True, unsnapped=(2,))
    write_trace(made, "fin", np.array([[1.5, 2.5], [2.5, 2.5]]), closed=False, unsnapped=())
    made.GetRootLayer().Save()
    saved = Sdf.Layer.FindOrOpen(str(tmp_path / "traces.usda"))
    for path in ("/Traces", "/Traces/outline", "/Traces/fin"):
        assert authored(saved, path) == authored(hand.GetRootLayer(), path)


CHAINS = """#usda 1.0
def Scope "Chains"
{
    custom bool celtex:periodicU = 1
    custom bool celtex:periodicV = 0
    def BasisCurves "chain_0000"
    {
        custom token celtex:label = "border:v1"
        custom int celtex:textureId = 2
        int[] curveVertexCounts = [3]
        point3f[] points = [(4, 5, 0), (5, 5, 0), (5, 6, 0)]
        texCoord2f[] primvars:st = [(0.25, 1), (0.5, 1), (0.75, 1)] (interpolation = "vertex")
        point3f[] primvars:P = [(1, 0, 0), (0, 1, 0), (0, 0, 1)] (interpolation = "vertex")
        uniform token type = "linear"
        uniform token wrap = "nonperiodic"
    }
}
"""


def test_chains_read_from_hand_written_usda_and_round_trip(rng, tmp_path):
    path = tmp_path / "chains.usda"
    path.write_text(CHAINS)
    (chain,), periodic = read_chain_layer(path)
    assert periodic == (True, False)
    assert (chain.label, chain.closed, chain.texture_id) == ("border:v1", False, 2)
    np.testing.assert_array_equal(chain.xy, [[4, 5], [5, 5], [5, 6]])
    np.testing.assert_array_equal(chain.st, [[0.25, 1], [0.5, 1], [0.75, 1]])
    np.testing.assert_array_equal(chain.P, np.eye(3))

    chains = [
        Chain(label="border:v1", closed=False, xy=rng.integers(0, 50, (9, 2)), st=rng.uniform(size=(9, 2)).astype(np.float32),
              P=rng.normal(size=(9, 3)).astype(np.float32), texture_id=2),
        Chain(label="silhouette", closed=True, xy=[[0, 0], [1, 0], [1, 1], [0, 1]], st=np.zeros((4, 2)),
              P=np.zeros((4, 3)), texture_id=1),
    ]
    stage = Usd.Stage.CreateInMemory()
    paths = write_chains(stage, "/Chains", chains)
    first = UsdGeom.BasisCurves(stage.GetPrimAtPath(paths[0]))
    assert first.GetTypeAttr().Get() == "linear" and first.GetWrapAttr().Get() == "nonperiodic"
    assert UsdGeom.BasisCurves(stage.GetPrimAtPath(paths[1])).GetWrapAttr().Get() == "periodic"
    write_chain_layer(tmp_path / "written.usda", chains, (False, True))
    back, periodic = read_chain_layer(tmp_path / "written.usda")
    assert periodic == (False, True)
    for a, b in zip(chains, back):
        assert (a.label, a.closed, a.texture_id) == (b.label, b.closed, b.texture_id)
        np.testing.assert_array_equal(a.xy, b.xy)
        np.testing.assert_array_equal(a.st, b.st)
        np.testing.assert_array_equal(a.P, b.P)
    assert read_chains(stage, "/Chains")[1].closed


MARKERS = """#usda 1.0
def Scope "Markers"
{
    custom bool celtex:periodicU = 1
    custom bool celtex:periodicV = 0
    def NurbsCurves "marker_0000"
    {
        custom token celtex:label = "silhouette"
        custom int celtex:textureId = 1
        int[] curveVertexCounts = [7]
        double[] knots = [-0.75, -0.5, -0.25, 0, 0.25, 0.5, 0.75, 1, 1.25, 1.5, 1.75]
        int[] order = [4]
        point3f[] points = [(0, 0, 0), (12, 0, 0), (12, 12, 0), (0, 12, 0), (0, 0, 0), (12, 0, 0), (12, 12, 0)]
        texCoord2f[] primvars:st = [(0, 0.5), (0.25, 0.5), (0.5, 0.5), (0.75, 0.5), (1, 0.5), (1.25, 0.5), (1.5, 0.5)] (interpolation = "vertex")
        point3f[] primvars:P = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 0), (1, 0, 0), (1, 1, 0)] (interpolation = "vertex")
        double2[] ranges = [(0, 1)]
    }
    def NurbsCurves "marker_0001"
    {
        custom token celtex:label = "outline"
        custom int celtex:textureId = 0
        int[] curveVertexCounts = [4]
        double[] knots = [0, 0, 0, 0, 1, 1, 1, 1]
        int[] order = [4]
        point3f[] points = [(0, 0, 0), (8, 16, 0), (24, 16, 0), (32, 0, 0)]
        double2[] ranges = [(0, 1)]
    }
}
"""


def test_markers_read_from_hand_written_usda_evaluate_as_their_splines(tmp_path):
    path = tmp_path / "markers.usda"
    path.write_text(MARKERS)
    (closed, bezier), periodic = read_marker_layer(path)
    assert periodic == (True, False)
    # a periodic uniform cubic over a square: at each knot (P[j-1] + 4 P[j] + P[j+1]) / 6
    square = np.array([[0, 0], [12, 0], [12, 12], [0, 12]], dtype=float)
    assert closed.closed and closed.n_control == 4 and closed.label == "silhouette" and closed.texture_id == 1
    for j, t in enumerate([0.0, 0.25, 0.5, 0.75]):
        expected = (square[j % 4] + 4 * square[(j + 1) % 4] + square[(j + 2) % 4]) / 6
        np.testing.assert_allclose(closed.evaluate([t])[0], expected, atol=1e-9)
    np.testing.assert_array_equal(closed.st_wrap, [1, 0])  # the repeated st entries are the first plus one in u
    np.testing.assert_allclose(closed.evaluate_st([1.0])[0] - closed.evaluate_st([0.0])[0], [1, 0], atol=1e-9)
    # one cubic Bezier span: at t = 1/2, (P0 + 3 P1 + 3 P2 + P3) / 8
    assert not bezier.closed and bezier.st is None and bezier.P is None and bezier.label == "outline"
    np.testing.assert_allclose(bezier.evaluate([0.5])[0], [16, 12], atol=1e-9)


@pytest.mark.parametrize("closed", [False, True])
def test_written_nurbs_evaluated_by_de_boor_equals_the_marker(rng, closed):
    marker = _marker(rng, 9, closed, st_wrap=(1, 0) if closed else (0, 0))
    stage = Usd.Stage.CreateInMemory()
    (path,) = write_markers(stage, "/Markers", [marker])
    curves = UsdGeom.NurbsCurves(stage.GetPrimAtPath(path))
    assert list(curves.GetOrderAttr().Get()) == [4]
    knots = np.asarray(curves.GetKnotsAttr().Get())
    points = np.asarray(curves.GetPointsAttr().Get(), dtype=np.float64)[:, :2]
    st = np.asarray(UsdGeom.PrimvarsAPI(curves).GetPrimvar("st").Get(), dtype=np.float64)
    assert UsdGeom.PrimvarsAPI(curves).GetPrimvar("st").GetInterpolation() == UsdGeom.Tokens.vertex
    assert len(knots) == len(points) + 4
    if closed:
        # USD's periodic form: knot[0] = knot[1] - (knot[-2] - knot[-3]), last CVs repeat the first
        assert knots[0] == pytest.approx(knots[1] - (knots[-2] - knots[-3]))
        assert knots[-1] == pytest.approx(knots[-2] + (knots[2] - knots[1]))
        np.testing.assert_array_equal(points[-3:], points[:3])
    else:
        assert knots[0] == knots[1] == knots[2] == knots[3] == 0 and knots[-1] == knots[-4] == 1
    for t in np.linspace(0, 1, 23):
        np.testing.assert_allclose(de_boor(knots, points, t), marker.evaluate([t])[0], atol=1e-9)
        # the st companion lives on the same parameter; a closed one carries its winding
        np.testing.assert_allclose(de_boor(knots, st, t), marker.evaluate_st([t])[0], atol=1e-6)


@pytest.mark.parametrize("closed", [False, True])
def test_marker_layer_round_trip(rng, closed, tmp_path):
    markers = [_marker(rng, 6, closed, st_wrap=(0, 1) if closed else (0, 0)),
               MarkerCurve(label="drawing", closed=closed, xy=rng.uniform(0, 99, (5, 2)))]
    write_marker_layer(tmp_path / "markers.usda", markers, (False, True))
    back, periodic = read_marker_layer(tmp_path / "markers.usda")
    assert periodic == (False, True)
    assert [m.label for m in back] == ["silhouette", "drawing"]
    t = np.linspace(0, 1, 57)
    for a, b in zip(markers, back):
        assert b.closed == closed and b.texture_id == a.texture_id
        np.testing.assert_allclose(b.evaluate(t), a.evaluate(t), atol=1e-9)
        np.testing.assert_allclose(b.tangent(t), a.tangent(t), atol=1e-9)
        np.testing.assert_array_equal(b.st_wrap, a.st_wrap)
        if a.st is not None:
            np.testing.assert_allclose(b.evaluate_st(t), a.evaluate_st(t), atol=1e-9)
            np.testing.assert_allclose(b.evaluate_P(t), a.evaluate_P(t), atol=1e-9)
        else:
            assert b.st is None and b.P is None


def test_reader_refuses_non_uniform_knots_naming_the_file(rng, tmp_path):
    path = tmp_path / "markers.usda"
    path.write_text(MARKERS.replace("[0, 0, 0, 0, 1, 1, 1, 1]", "[0, 0, 0, 0, 0.5, 1, 1, 1]"))
    with pytest.raises(BadInput, match="uniform") as info:
        read_marker_layer(path)
    assert info.value.file == str(path)
    stage = Usd.Stage.CreateInMemory()
    (prim,) = write_markers(stage, MARKERS_ROOT, [_marker(rng, 6, False)])
    UsdGeom.NurbsCurves(stage.GetPrimAtPath(prim)).GetKnotsAttr().Set([0, 0, 0, 0, 0.2, 0.7, 1, 1, 1, 1])
    with pytest.raises(ValueError, match="uniform"):
        read_markers(stage, MARKERS_ROOT)


ST_CURVES = """#usda 1.0
def Scope "Markers"
{
    def "Pairs"
    {
        def "stripe"
        {
            def BasisCurves "curve"
            {
                point3f[] points.timeSamples = { 1: [(0.1, 0.5, 0), (0.9, 0.5, 0)], 2: [] }
                uniform token type = "linear"
                uniform token wrap = "nonperiodic"
            }
        }
    }
    def BasisCurves "elsewhere"
    {
        point3f[] points = [(0.1, 0.5, 0), (0.9, 0.5, 0)]
        uniform token type = "linear"
    }
}
"""


def test_st_curves_are_read_under_the_pairs_scope_only():
    stage = _stage(ST_CURVES)
    xy, closed = read_curve_points(stage, "/Markers/Pairs/stripe/curve", "/Markers/Pairs", 1, "pair stripe")
    np.testing.assert_allclose(xy, [[0.1, 0.5], [0.9, 0.5]], atol=1e-7)
    assert closed is False
    with pytest.raises(BadInput, match="must lie under the marker pairs scope"):
        read_curve_points(stage, "/Markers/elsewhere", "/Markers/Pairs", 1, "pair stripe")
    with pytest.raises(BadInput, match="has no points on frame 2"):
        read_curve_points(stage, "/Markers/Pairs/stripe/curve", "/Markers/Pairs", 2, "pair stripe")


def _line(label: str, length: float, y: float, st=(0.5, 0.5)) -> MarkerCurve:
    """A straight marker; its st constant, by default inside the texture (on no border)."""
    return MarkerCurve(label=label, closed=False, xy=np.stack([np.linspace(0, length, 4), np.full(4, y)], axis=1),
                       st=np.tile(st, (4, 1)), P=np.zeros((4, 3)), texture_id=1)


def test_every_listed_selector_names_its_marker_longest_first():
    markers = [_line("border:u0", 10, 0), _line("silhouette", 50, 1), _line("border:u0", 30, 2),
               _line("border:v1", 5, 3), _line("border:u0", 20, 4)]
    named = model_selectors(markers)
    assert [s for s, _ in named] == ["silhouette:0", "border:u0:0", "border:u0:1", "border:u0:2", "border:v1:0"]
    assert [round(m.length()) for s, m in named if s.startswith("border:u0")] == [30, 20, 10]
    for selector, marker in named:
        assert select_model_marker(markers, selector, 1) is marker
    assert select_model_marker(markers, "border:u0", 1) is named[1][1]  # no index: the longest
    with pytest.raises(BadInput, match="no model marker 'border:u0:3' on frame 1"):
        select_model_marker(markers, "border:u0:3", 1)


def test_a_silhouette_lying_on_a_border_answers_to_the_border_s_name_too():
    """A border seen edge-on is found as part of the outline, labelled a silhouette: a pair
    naming the border still gets it (after the markers labelled with the border)."""
    edge_on = _line("silhouette", 40, 1, st=(0.3, 0.02))   # v within the tolerance of 0 all along
    markers = [_line("silhouette", 90, 0), edge_on, _line("border:u0", 30, 2)]
    assert select_model_marker(markers, "border:v0", 1) is edge_on
    assert select_model_marker(markers, "silhouette:1", 1) is edge_on  # and still by its own name
    assert select_model_marker(markers, "border:u0", 1) is markers[2]
    with pytest.raises(BadInput, match="no model marker 'border:u0:1' on frame 1"):
        select_model_marker(markers, "border:u0:1", 1)                 # the other silhouettes lie on no border
    real = _line("border:v0", 20, 3, st=(0.5, 0.0))
    assert select_model_marker([*markers, real], "border:v0", 1) is real  # a marker labelled so comes first
    assert select_model_marker([*markers, real], "border:v0:1", 1) is edge_on
    with pytest.raises(BadInput, match="no model marker 'border:v0'"):
        select_model_marker(markers, "border:v0", 1, periodic=(False, True))  # v wraps: no border there
    short = _line("silhouette", 6, 1, st=(0.3, 0.0))                  # under 8 px on it: no stretch to pair
    with pytest.raises(BadInput, match="no model marker 'border:v0'"):
        select_model_marker([short], "border:v0", 1)


def test_border_aliases_are_the_border_names_that_resolve_to_silhouettes():
    """What ``celtex markers list`` shows beside an edge-on silhouette: each alias resolves to
    that silhouette, and no other border name on the frame does."""
    edge_on = _line("silhouette", 40, 1, st=(0.3, 0.02))
    corner = MarkerCurve(label="silhouette", closed=False,                 # on u0 for 30 px, then on v1 for 20 px
                         xy=np.array([[0.0, 5], [30, 5], [30.001, 5], [30, 25]]), st=np.array([[0.0, .4], [0.0, .9],
                                                                                            [.5, 1.0], [.9, 1.0]]),
                         P=np.zeros((4, 3)), texture_id=1)
    markers = [_line("silhouette", 90, 0), edge_on, corner, _line("border:v0", 20, 3, st=(0.5, 0.0))]
    aliases = border_aliases(markers)
    assert [(s, next(k for k, m in enumerate(markers) if m is marker)) for s, marker in aliases] == [
        ("border:u0:0", 2), ("border:v0:1", 1), ("border:v1:0", 2)]
    for selector, marker in aliases:
        assert select_model_marker(markers, selector, 1) is marker
    for selector in ("border:u1:0", "border:v0:2", "border:u0:1", "border:v1:1"):
        with pytest.raises(BadInput):
            select_model_marker(markers, selector, 1)
    assert border_aliases(markers, periodic=(True, True)) == []  # both axes wrap: no borders at all
