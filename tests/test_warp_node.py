"""The warp node's §6.3 extra markers and marker points, on a plane seen obliquely.

The model is a flat rectangle (``grid_patch``), so its surface point at (u, v) is known in
closed form and so is that point's projection: the answers here do not come from the code
under test. The node runs as the engine runs it (``WarpNode.compute`` on a shot stage and
marker layers in files), with a small stand-in for the engine's compute context.

Its four borders are detected-style model markers paired with identical drawing markers, so
they hold the plane where it is; the §6.3 markers added on top are then the only thing that
moves it. The lift itself is also checked on a uv-sphere, across its seam and at its poles.
"""

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from celtex.graph.errors import BadInput
from celtex.nodes.camera import camera_from_usd, look_at_camera
from celtex.nodes.curves import MarkerCurve
from celtex.nodes.fit import fit_points
from celtex.nodes.markers_layer import MARKERS_ROOT, read_pairs, write_markers, write_periodic
from celtex.nodes.mesh import grid_patch, uv_sphere, write_usd_mesh
from celtex.nodes.surface_lift import lift_st
from celtex.nodes.warp import WarpNode
from celtex.nodes.warp_equations import MarkerPairSamples
from celtex.nodes.warp_pairs import frame_markers

WIDTH, HEIGHT = 320, 240
PLANE_W, PLANE_H = 2.0, 1.5
N_U, N_V = 16, 12
SHIFT = np.array([3.0, -1.5])  # px: where the drawing moves the extra marker
BORDERS = {"left": ((0, 0), (0, 1)), "right": ((1, 0), (1, 1)), "bottom": ((0, 0), (1, 0)), "top": ((0, 1), (1, 1))}
FOLD = np.array([[0.5, 0.3], [0.5, 0.5], [0.5, 0.7]])  # the extra marker in (u, v)


def plane_point(st: np.ndarray) -> np.ndarray:
    """The analytic surface of grid_patch(PLANE_W, PLANE_H, ...) at (u, v)."""
    st = np.atleast_2d(st)
    return np.column_stack([(st[:, 0] - 0.5) * PLANE_W, (st[:, 1] - 0.5) * PLANE_H, np.zeros(len(st))])


def st_line(a, b, n: int = 400) -> np.ndarray:
    return np.asarray(a, float) + np.linspace(0.0, 1.0, n)[:, None] * (np.asarray(b, float) - np.asarray(a, float))


class Context:
    """What the engine hands a node's compute, for one frame."""

    node_path = "/Graph/Warp"

    def __init__(self, stage, inputs: dict[str, list[Path]], out: Path, frame: float = 1.0, **params):
        self._stage, self.inputs, self._out, self.frame = stage, inputs, out, frame
        self.resolution = (WIDTH, HEIGHT)
        self.messages: list[tuple[str, str]] = []
        self.params = {p.name: p.default for p in WarpNode.params}
        self.params.update(model="/Model/Mesh", camera="/Camera", pairs="/Markers/Pairs", **params)

    def stage(self):
        return self._stage

    def output(self, name: str) -> Path:
        return self._out / f"{name}.usda"

    def log(self, message: str) -> None:
        self.note(message)

    def note(self, text: str, where=None, subject=None) -> None:
        self.messages.append(("note", text))

    def warn(self, text: str, where=None, subject=None) -> None:
        self.messages.append(("warning", text))


def _curve(stage, path: str, points, closed: bool = False) -> None:
    curves = UsdGeom.BasisCurves.Define(stage, path)
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreateWrapAttr(UsdGeom.Tokens.periodic if closed else UsdGeom.Tokens.nonperiodic)
    pts = np.zeros((len(points), 3))
    pts[:, :2] = points
    curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    curves.CreateCurveVertexCountsAttr(Vt.IntArray([len(points)]))


def _pair(stage, name: str, model: str, drawing: str, weight: float = 1.0):
    prim = stage.DefinePrim(f"/Markers/Pairs/{name}")
    prim.CreateAttribute("celtex:model", Sdf.ValueTypeNames.String).Set(model)
    prim.CreateRelationship("celtex:drawing").SetTargets([Sdf.Path(drawing)])
    prim.CreateAttribute("celtex:weight", Sdf.ValueTypeNames.Float).Set(weight)
    return prim


class Scene:
    """A plane, an oblique camera, its four borders as identity pairs, and marker layers."""

    def __init__(self, root: Path):
        self.root = root
        self.stage = Usd.Stage.CreateNew(str(root / "shot.usda"))
        self.mesh = grid_patch(PLANE_W, PLANE_H, N_U, N_V)
        write_usd_mesh(self.stage, "/Model/Mesh", self.mesh)
        look = look_at_camera((0.9, -1.6, 2.4), (0.0, 0.0, 0.0), vertical_fov_deg=50.0, width=WIDTH, height=HEIGHT)
        camera = UsdGeom.Camera.Define(self.stage, "/Camera")
        camera.CreateFocalLengthAttr(24.0)
        camera.CreateHorizontalApertureAttr(36.0)
        camera.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
        camera.AddTransformOp().Set(Gf.Matrix4d(look.camera_to_world.T.tolist()))
        self.camera = camera_from_usd(camera.GetPrim(), Usd.TimeCode(1.0), WIDTH, HEIGHT)
        UsdGeom.Scope.Define(self.stage, "/Markers/Pairs")
        self.model_markers: list[MarkerCurve] = []
        self.drawing_markers: list[MarkerCurve] = []
        for i, (name, (a, b)) in enumerate(BORDERS.items()):
            st = st_line(a, b)
            P = plane_point(st)
            fit = fit_points(self.project(P), companions=(st, P), max_error=0.05)
            self.model_markers.append(MarkerCurve(f"border:{name}", False, fit.ctrl, fit.companions[0], fit.companions[1], 1))
            self.drawing_markers.append(MarkerCurve(name, False, fit.ctrl))
            _pair(self.stage, name, f"border:{name}", f"/Markers/Strokes/{name}")

    def project(self, P: np.ndarray) -> np.ndarray:
        return self.camera.project(P)[0]

    def add_drawing(self, name: str, xy: np.ndarray) -> None:
        self.drawing_markers.append(MarkerCurve(name, False, fit_points(xy, max_error=0.05).ctrl))

    def layers(self) -> dict[str, list[Path]]:
        paths = {}
        for wire, markers in (("model_markers", self.model_markers), ("drawing_markers", self.drawing_markers)):
            layer = Usd.Stage.CreateNew(str(self.root / f"{wire}.usda"))
            write_markers(layer, MARKERS_ROOT, markers)
            write_periodic(layer.GetPrimAtPath(MARKERS_ROOT), (False, False))
            layer.GetRootLayer().Save()
            paths[wire] = [self.root / f"{wire}.usda"]
        return paths

    def markers(self):
        """The frame's warp markers, read as the node reads them."""
        drawing = {m.label: m for m in self.drawing_markers}
        return frame_markers(self.stage, read_pairs(self.stage, "/Markers/Pairs", 1.0), "/Markers/Pairs", 1.0,
                             model_markers=self.model_markers, drawing_markers=drawing, mesh=self.mesh,
                             camera=self.camera, samples=256, periodic=(False, False))

    def warp(self, **params) -> tuple[np.ndarray, np.ndarray]:
        """Run the node (``params`` over the defaults); the (V, 2) screen points of the plane's
        vertices before and after."""
        self.stage.GetRootLayer().Save()
        out = self.root / "out"
        out.mkdir(exist_ok=True)
        self.context = Context(self.stage, self.layers(), out, **params)  # its messages, for the tests
        WarpNode().compute(self.context)
        over = Usd.Stage.Open(str(out / "mesh.usda"))
        warped = np.asarray(UsdGeom.Mesh.Get(over, "/Model/Mesh").GetPointsAttr().Get(1.0), dtype=np.float64)
        before = self.mesh.source_points()
        return self.project(before), self.project(warped)


@pytest.fixture
def scene(tmp_path) -> Scene:
    return Scene(tmp_path)


def add_fold(scene: Scene, shift=SHIFT, weight: float = 1.0) -> None:
    """The extra marker: a curve in st under the pairs scope, drawn ``shift`` px aside."""
    _curve(scene.stage, "/Markers/Pairs/Extra/fold", FOLD)
    _pair(scene.stage, "fold", "st:/Markers/Pairs/Extra/fold", "/Markers/Strokes/fold", weight)
    scene.add_drawing("fold", scene.project(plane_point(st_line(FOLD[0], FOLD[-1]))) + shift)


def test_an_extra_marker_lifted_and_projected_lands_on_the_plane_s_analytic_projection(scene):
    add_fold(scene)
    (fold,) = [m for m in scene.markers() if m.name == "fold"]
    assert isinstance(fold, MarkerPairSamples) and not fold.closed
    expected = scene.project(plane_point(fold.model_st))
    error = np.linalg.norm(fold.model_xy - expected, axis=1)
    print(f"extra marker vs analytic projection: max {error.max():.2e} px over {len(error)} samples")
    assert error.max() < 1e-5  # measured 1.05e-6 px: float32 st in the curve prim
    np.testing.assert_allclose(fold.model_P, plane_point(fold.model_st), atol=1e-9)
    # the samples run the whole curve, end to end, along u = 0.5
    np.testing.assert_allclose(fold.model_st[[0, -1]], FOLD[[0, -1]], atol=1e-9)
    np.testing.assert_allclose(fold.model_st[:, 0], 0.5, atol=1e-9)


def test_an_extra_pair_drawn_a_few_pixels_aside_moves_the_vertices_near_it_by_that_shift(scene):
    add_fold(scene)
    before, after = scene.warp()
    moved = after - before
    st = scene.mesh.st[np.argsort(scene.mesh.source_point)]
    on_fold = (np.abs(st[:, 0] - 0.5) < 1e-9) & (st[:, 1] > 0.3 + 1e-9) & (st[:, 1] < 0.7 - 1e-9)
    on_border = (np.minimum(st, 1 - st).min(axis=1) < 1e-9)
    shift = np.linalg.norm(SHIFT)
    along = np.linalg.norm(moved[on_fold] - SHIFT, axis=1)
    far = np.linalg.norm(moved[on_border], axis=1)
    print(f"fold vertices: |moved - shift| max {along.max():.3f} px of a {shift:.2f} px shift; "
          f"border vertices: moved max {far.max():.3f} px, mean {far.mean():.3f} px")
    assert along.max() < 0.17  # px; measured 0.085
    assert far.max() < 0.2  # px; measured 0.106
    # and between the fold and the side borders the move falls off steadily, on both sides
    middle = np.abs(st[:, 1] - 0.5) < 1e-9
    for side in (st[:, 0] >= 0.5 - 1e-9, st[:, 0] <= 0.5 + 1e-9):
        row = middle & side
        profile = np.linalg.norm(moved[row], axis=1)[np.argsort(np.abs(st[row, 0] - 0.5))]
        assert np.all(np.diff(profile) < 0), profile

def _fold_effect(root: Path, weight: float = 1.0, **params) -> tuple[float, float, float]:
    """A fresh scene with the fold pair (weight ``weight``) warped by the node with ``params``:
    how far the fold's vertices miss the shift, how far the borders move, and how far the
    vertex (u, v) = (0.25, 0.5), between the fold and the left border, moves (px)."""
    root.mkdir()
    scene = Scene(root)
    add_fold(scene, weight=weight)
    before, after = scene.warp(exact=False, **params)  # the paper's eqs. (3)-(4) alone: the exact stage would hide them
    moved = after - before
    st = scene.mesh.st[np.argsort(scene.mesh.source_point)]
    on_fold = (np.abs(st[:, 0] - 0.5) < 1e-9) & (st[:, 1] > 0.3 + 1e-9) & (st[:, 1] < 0.7 - 1e-9)
    on_border = np.minimum(st, 1 - st).min(axis=1) < 1e-9
    between = int(np.argmin(np.linalg.norm(st - [0.25, 0.5], axis=1)))
    return (float(np.linalg.norm(moved[on_fold] - SHIFT, axis=1).max()),
            float(np.linalg.norm(moved[on_border], axis=1).max()), float(np.linalg.norm(moved[between])))


def test_the_node_s_pair_weight_epsilon_and_f_change_the_warp_as_the_paper_says(tmp_path):
    """Through the node, as authored: a heavier fold pair (celtex:weight, eq. 4) pulls its
    vertices closer to its drawing and drags the borders more; a larger ε (§6.1) makes the
    warp less precise; a larger f fades the far borders' pull, leaving the nearest markers
    (the fold, the left border) to share the vertex between them."""
    miss, border, between = _fold_effect(tmp_path / "default")  # measured 0.085, 0.106, 1.52 px
    heavy_miss, heavy_border, _ = _fold_effect(tmp_path / "heavy", weight=4.0)  # measured 0.022, 0.387
    assert heavy_miss < 0.5 * miss and heavy_border > 2 * border
    smooth_miss, _, _ = _fold_effect(tmp_path / "smooth", epsilon=1e-2)  # measured 1.24
    assert smooth_miss > 5 * miss
    moves = [between] + [_fold_effect(tmp_path / f"f{f}", f=f)[2] for f in (1.5, 5.0)]  # measured 1.21, 1.93
    assert moves[1] < moves[0] - 0.15 < moves[2] - 0.3, moves


def test_without_extra_markers_the_identity_borders_leave_the_plane_in_place(scene):
    before, after = scene.warp()
    print(f"identity borders alone: vertices moved at most {np.abs(after - before).max():.1e} px")
    assert np.abs(after - before).max() < 1e-6


def test_a_marker_point_pins_its_vertex_to_the_drawing_point(scene):
    pin_st = np.array([0.25, 0.5])  # a grid vertex: u = 4/16, v = 6/12
    target = scene.project(plane_point(pin_st))[0] + np.array([4.0, -3.0])
    pair = _pair(scene.stage, "pin", "st:point", "/Markers/Pairs/pin/drawn")  # relative to the pair prim
    _curve(scene.stage, f"{pair.GetPath()}/point", pin_st[None])
    _curve(scene.stage, f"{pair.GetPath()}/drawn", target[None])
    before, after = scene.warp()
    st = scene.mesh.st[np.argsort(scene.mesh.source_point)]
    vertex = int(np.argmin(np.linalg.norm(st - pin_st, axis=1)))
    miss = np.linalg.norm(after[vertex] - target)
    print(f"marker point: vertex lands {miss:.4f} px from its drawing point (moved "
          f"{np.linalg.norm(after[vertex] - before[vertex]):.3f} px)")
    assert miss < 0.06  # measured 0.029 px
    on_border = (np.minimum(st, 1 - st).min(axis=1) < 1e-9)
    assert np.linalg.norm(after[on_border] - before[on_border], axis=1).max() < 0.5  # measured 0.24 px


@pytest.mark.parametrize("model, points, message", [
    ("st:/Markers/Extra/fold", None, "must lie under the marker pairs scope"),
    ("st:/Markers/Pairs/Extra/fold", [[0.5, 0.3], [1.6, 0.5]], "lie on no triangle"),
    ("st:/Markers/Pairs/Extra/nothing", None, "is not a BasisCurves prim"),
])
def test_a_bad_extra_marker_names_its_pair_and_says_what_is_wrong(scene, model, points, message):
    _curve(scene.stage, "/Markers/Pairs/Extra/fold", points if points is not None else FOLD)
    _curve(scene.stage, "/Markers/Extra/fold", FOLD)
    _pair(scene.stage, "fold", model, "/Markers/Strokes/fold")
    scene.add_drawing("fold", scene.project(plane_point(FOLD)))
    with pytest.raises(BadInput, match=message) as error:
        scene.markers()
    assert "marker pair /Markers/Pairs/fold" in str(error.value)


def test_a_marker_point_whose_drawing_side_is_a_curve_is_refused(scene):
    pair = _pair(scene.stage, "pin", "st:point", "/Markers/Pairs/pin/drawn")
    _curve(scene.stage, f"{pair.GetPath()}/point", [[0.25, 0.5]])
    _curve(scene.stage, f"{pair.GetPath()}/drawn", [[100.0, 100.0], [120.0, 100.0]])
    with pytest.raises(BadInput, match="must have one point, it has 2"):
        scene.markers()


def test_lifting_st_onto_a_uv_sphere_follows_the_analytic_sphere_across_its_seam_and_poles():
    mesh = uv_sphere(1.0, 48, 24)
    rng = np.random.default_rng(3)
    st = np.concatenate([rng.random((2000, 2)), [[0.999, 0.5], [0.0, 0.5], [0.3, 0.0], [0.31, 0.01], [0.7, 1.0]]])
    P = lift_st(mesh, st)
    lon, colat = 2 * np.pi * st[:, 0], np.pi * st[:, 1]
    exact = np.column_stack([np.sin(colat) * np.sin(lon), -np.cos(colat), np.sin(colat) * np.cos(lon)])
    edge = 2 * np.pi / 48
    error = np.linalg.norm(P - exact, axis=1)
    print(f"lift onto a 48 x 24 uv-sphere: max {error.max():.4f}, mean {error.mean():.4f} (edge {edge:.3f})")
    assert error.max() < 0.1 * edge  # the facets' own departure from the sphere
    np.testing.assert_allclose(lift_st(mesh, st + [1.0, 0.0]), P, atol=1e-12)  # u wraps
    with pytest.raises(ValueError, match=r"the first #1 at \(u, v\) = \(0.5, 1.3\)"):
        lift_st(mesh, [[0.5, 0.5], [0.5, 1.3]])


def test_a_stroke_over_part_of_a_border_pulls_only_that_part_and_the_node_says_so(scene):
    """A border partly hidden in the drawing (issue 12): the artist strokes the 40 % that shows
    (here exactly where the model's border lies). Paired whole, the model border would be
    stretched onto the short stroke; paired by where the stroke's ends lie, the plane stays
    where it is. A ``celtex:modelRange`` on the pair gives the stretch instead."""
    shown = scene.project(plane_point(st_line((0, 0), (0, 0.4))))
    (k,) = [i for i, m in enumerate(scene.drawing_markers) if m.label == "left"]
    scene.drawing_markers[k] = MarkerCurve("left", False, fit_points(shown, max_error=0.05).ctrl)
    before, after = scene.warp()
    moved = np.linalg.norm(after - before, axis=1)
    st = scene.mesh.st[np.argsort(scene.mesh.source_point)]
    left = st[:, 0] < 1e-9
    print(f"left border vertices: moved max {moved[left].max():.3f} px; all: max {moved.max():.3f} px")
    assert moved[left].max() < 0.2  # px; measured 0.000 (paired whole, celtex:modelRange = (0, 1): 44.0)
    ((level, note),) = [m for m in scene.context.messages if m[1].startswith("open pairs run along")]
    assert level == "note" and "left along border:left (0.00-0." in note
    scene.stage.GetPrimAtPath("/Markers/Pairs/left").CreateAttribute(
        "celtex:modelRange", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(0.0, 0.2))
    _, squeezed = scene.warp()
    assert any("left along border:left (0.00-0.20;" in text for _, text in scene.context.messages)
    assert np.linalg.norm(squeezed - before, axis=1)[left].max() > 10.0  # the 0.2-0.4 stretch pulled on
