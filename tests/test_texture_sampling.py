"""Texture sampling that does what the file says (nodes/render.py): its colour space, and how
each texture axis wraps outside [0, 1].

The textures hold their own texture coordinates (R = u, G = v at every texel centre, a ramp
that bilinear and trilinear filtering reproduce exactly), so what a pixel shows says where
the render sampled; the meshes are fronto-parallel quads, so the st under every pixel centre
is known in closed form.
"""

from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom

from celtex.graph.errors import BadInput
from celtex.nodes.camera import camera_from_usd, look_at_camera
from celtex.nodes.colour import SCENE_LINEAR, to_scene_linear
from celtex.nodes.imageio import Image, read_image, write_exr, write_png8
from celtex.nodes.mesh import TriMesh, grid_patch, write_usd_mesh
from celtex.nodes.render import RenderNode, TexturedMesh, render_textured, texture_colourspace

WIDTH, HEIGHT = 128, 96
CAMERA = look_at_camera((0, 0, 4), (0, 0, 0), vertical_fov_deg=40, width=WIDTH, height=HEIGHT)


def st_texture(n: int = 64) -> np.ndarray:
    """R = u, G = v at every texel centre (row 0 is the top, v = 1), B = 0."""
    u, row = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n)
    return np.stack([u, 1.0 - row, np.zeros_like(u)], axis=2).astype(np.float32)


def quad(corners_xy, st_min, st_max, depth: float = 4.0) -> TriMesh:
    """A fronto-parallel quad whose corners project to (x0, y0), (x1, y1), with st running
    from ``st_min`` at its bottom-left to ``st_max`` at its top-right."""
    (x0, y0), (x1, y1) = corners_xy
    xy = np.array([[x0, y1], [x1, y1], [x1, y0], [x0, y0]], float)
    (u0, v0), (u1, v1) = st_min, st_max
    st = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]], float)
    return TriMesh(CAMERA.unproject(xy, np.full(4, depth)), [[0, 1, 2], [0, 2, 3]], st, [0, 0], np.arange(4))


def pixel_st(corners_xy, st_min, st_max) -> np.ndarray:
    """The st under every pixel centre (H, W, 2) of :func:`quad` (linear on screen: the quad
    is fronto-parallel)."""
    (x0, y0), (x1, y1) = corners_xy
    cols, rows = np.meshgrid(np.arange(WIDTH) + 0.5, np.arange(HEIGHT) + 0.5)
    (u0, v0), (u1, v1) = st_min, st_max
    return np.stack([u0 + (cols - x0) / (x1 - x0) * (u1 - u0), v0 + (y1 - rows) / (y1 - y0) * (v1 - v0)], axis=2)


# --- colour space ---------------------------------------------------------------------------

def _image(colourspace, pixel_type) -> Image:
    return Image(np.zeros((1, 1, 3), np.float32), ("R", "G", "B"), colourspace, False, (0, 0, 1, 1), (0, 0, 1, 1),
                 pixel_type)


@pytest.mark.parametrize("tag, pixel_type, expected", [
    (None, "uint8", "sRGB Encoded Rec.709 (sRGB)"),      # untagged 8-bit paint
    (None, "uint16", "sRGB Encoded Rec.709 (sRGB)"),
    (None, "half", SCENE_LINEAR),                         # untagged float: scene-linear
    (None, "float", SCENE_LINEAR),
    ("data", "float", "data"),                            # what the file says, as it says it
    ("srgb_rec709_scene", "uint8", "srgb_rec709_scene"),
    ("lin_ap1_scene", "half", "lin_ap1_scene"),
    ("sRGB", "uint8", "sRGB Encoded Rec.709 (sRGB)"),    # older OpenImageIO names
    ("linear", "float", "Linear Rec.709 (sRGB)"),
])
def test_auto_takes_the_colour_space_the_file_declares(tag, pixel_type, expected):
    assert texture_colourspace(_image(tag, pixel_type)) == expected
    assert texture_colourspace(_image(tag, pixel_type), "ACEScct") == "ACEScct"  # an explicit name wins


class Context:
    """What the engine hands the render node's compute, for frame 1."""

    node_path = "/Graph/Render"

    def __init__(self, stage, warp_layer: Path, out: Path, **params):
        self._stage, self._out, self.frame = stage, out, 1.0
        self.inputs = {"mesh": [warp_layer]}
        self.resolution = (WIDTH, HEIGHT)
        self.params = {p.name: p.default for p in RenderNode.params}
        self.params.update(model="/Model/Mesh", camera="/Camera", **params)

    def stage(self):
        return self._stage

    def output(self, name: str) -> Path:
        return self._out / f"{name}.exr"

    def log(self, message: str) -> None:
        pass


@pytest.fixture
def plane_shot(tmp_path):
    """A shot stage with a 2 x 2 plane facing a camera at 4 units, and a warp layer that
    leaves the plane where it is."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "shot.usda"))
    mesh = grid_patch(2.0, 2.0, 1, 1)
    write_usd_mesh(stage, "/Model/Mesh", mesh)
    camera = UsdGeom.Camera.Define(stage, "/Camera")
    camera.CreateFocalLengthAttr(24.0 / 2 / np.tan(np.radians(20.0)))  # 40° vertical field of view
    camera.CreateVerticalApertureAttr(24.0)
    camera.CreateHorizontalApertureAttr(24.0 * WIDTH / HEIGHT)
    camera.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    camera.AddTranslateOp().Set(Gf.Vec3d(0, 0, 4))
    stage.GetRootLayer().Save()
    warp = Usd.Stage.CreateNew(str(tmp_path / "warp.usda"))
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/Model/Mesh")).GetPointsAttr().Get()
    warp.OverridePrim("/Model/Mesh").CreateAttribute("points", Sdf.ValueTypeNames.Point3fArray).Set(points, 1.0)
    warp.GetRootLayer().Save()
    return stage, tmp_path / "warp.usda", camera_from_usd(camera.GetPrim(), Usd.TimeCode(1.0), WIDTH, HEIGHT)


def _render_node(plane_shot, tmp_path, texture: Path, **params) -> np.ndarray:
    stage, warp_layer, _ = plane_shot
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    RenderNode().compute(Context(stage, warp_layer, out, texture=texture, **params))
    return read_image(out / "beauty.exr").pixels


def _at_st(rgba: np.ndarray, camera, st) -> np.ndarray:
    """The rendered pixel whose centre lies nearest the plane's point at ``st``."""
    xy, _ = camera.project(np.array([[2.0 * (st[0] - 0.5), 2.0 * (st[1] - 0.5), 0.0]]))
    return rgba[int(xy[0, 1]), int(xy[0, 0])]


def test_a_float_exr_tagged_as_data_renders_its_values_unchanged(plane_shot, tmp_path):
    texture = tmp_path / "st.exr"
    write_exr(texture, st_texture(), ("R", "G", "B"), attributes={"oiio:ColorSpace": "data"})
    rgba = _render_node(plane_shot, tmp_path, texture)
    pixel = _at_st(rgba, plane_shot[2], (0.25, 0.75))
    print(f"st (0.25, 0.75) renders as ({pixel[0]:.4f}, {pixel[1]:.4f})")
    # within the st a pixel spans (1/40 of the plane per pixel here) of where it was asked
    assert np.abs(pixel[:2] - [0.25, 0.75]).max() < 0.02 and pixel[2] == 0.0 and pixel[3] == 1.0
    # an explicit colour space is still obeyed: read as sRGB, the same texel goes through
    # the sRGB decoding and the gamut change to ACEScg (the old default: (0.209, 0.482))
    srgb = _render_node(plane_shot, tmp_path, texture, texture_colourspace="sRGB Encoded Rec.709 (sRGB)")
    converted = to_scene_linear(np.array([[pixel[:3]]], np.float32), "sRGB Encoded Rec.709 (sRGB)")[0, 0]
    assert np.abs(_at_st(srgb, plane_shot[2], (0.25, 0.75))[:3] - converted).max() < 1e-3
    assert abs(converted[0] - 0.209) < 0.01 and abs(converted[1] - 0.482) < 0.01


def test_untagged_files_are_srgb_when_8_bit_and_scene_linear_when_float(plane_shot, tmp_path):
    grey = np.full((8, 8, 3), 0.5, np.float32)
    write_exr(tmp_path / "grey.exr", grey, ("R", "G", "B"))
    write_png8(tmp_path / "grey.png", grey)
    linear = _render_node(plane_shot, tmp_path, tmp_path / "grey.exr")
    encoded = _render_node(plane_shot, tmp_path, tmp_path / "grey.png")
    centre = (HEIGHT // 2, WIDTH // 2)
    assert np.allclose(linear[centre][:3], 0.5, atol=1e-6)  # ACEScg already: no conversion
    # 128/255 sRGB-decoded is 0.2158 in linear Rec.709; a grey keeps its value in ACEScg
    assert np.allclose(encoded[centre][:3], 0.2158, atol=2e-3)


def test_a_colour_space_the_config_does_not_know_is_refused_naming_the_file(plane_shot, tmp_path):
    texture = tmp_path / "odd.exr"
    # (OpenImageIO keeps a name it does not know only as the EXR's colorInteropID)
    write_exr(texture, st_texture(8), ("R", "G", "B"), attributes={"colorInteropID": "my_studio_log"})
    assert read_image(texture).colourspace == "my_studio_log"
    with pytest.raises(BadInput, match="oiio:ColorSpace 'my_studio_log'.*texture_colourspace") as error:
        _render_node(plane_shot, tmp_path, texture)
    assert str(error.value.file) == str(texture)  # the engine puts it in the message


# --- wrap modes -----------------------------------------------------------------------------

def test_clamp_keeps_st_exact_at_the_borders_where_repeat_blends_the_opposite_edge():
    """An exact render: the quad's st covers [0, 1]^2 and the texture holds st. Under clamp
    no covered pixel is off its st by 0.1; under repeat the border pixels blend texels of
    the far edge into theirs (the issue: 0.3-1.3 % of pixels past 0.1, all at st 0 or 1)."""
    corners = [(20.3, 10.6), (107.7, 84.2)]   # edges off the pixel grid, corners inside pixels
    truth = pixel_st(corners, (0, 0), (1, 1))
    errors = {}
    for wrap in ("clamp", "repeat"):
        rgba, _ = render_textured(TexturedMesh(quad(corners, (0, 0), (1, 1)), st_texture(16), wrap_u=wrap,
                                               wrap_v=wrap), CAMERA)
        covered = rgba[..., 3] > 0.999
        st = rgba[..., :2] / np.maximum(rgba[..., 3:], 1e-9)
        errors[wrap] = np.abs(st - truth)[covered].max(axis=1)
        assert covered.sum() > 5000
    print({w: f"max {e.max():.3f}, past 0.1: {np.mean(e > 0.1):.2%}" for w, e in errors.items()})
    # clamp: off by at most half a texel's st (1/32) where the ramp stops at the edge texel
    # centres (measured max 0.022)
    assert errors["clamp"].max() < 0.04
    assert np.mean(errors["repeat"] > 0.1) > 0.02  # measured 8.3 % of covered pixels (a small quad)


def _ramp_along(wrap: str, x: np.ndarray, n: int) -> np.ndarray:
    """What a texel-centred ramp R = x (n texels) reads at coordinate x under ``wrap``
    (bilinear filtering; edges ramp only between the first and last texel centres)."""
    inside = lambda t: np.clip(t, 0.5 / n, 1 - 0.5 / n)  # noqa: E731
    if wrap == "repeat":
        return inside(x % 1.0)
    if wrap == "mirror":
        folded = x % 2.0
        return inside(np.minimum(folded, 2.0 - folded))
    if wrap == "black":
        return np.where((x >= 0) & (x <= 1), inside(x), 0.0)
    return inside(x)


@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror", "black"])
@pytest.mark.parametrize("axis", [0, 1])
def test_each_wrap_mode_reads_the_known_texture_outside_0_1_as_it_should(wrap, axis):
    """st from -1 to 2 on a quad magnified 20 px a texel: along the axis under test every
    pixel reads what the mode says (the other axis clamps); pixels within a texel of an
    integer st, where bilinear filtering mixes two cells, are left out."""
    n, corners = 8, [(4.0, 0.0), (124.0, 96.0)]
    wraps = {"wrap_u": "clamp", "wrap_v": "clamp"}
    wraps[("wrap_u", "wrap_v")[axis]] = wrap
    rgba, _ = render_textured(TexturedMesh(quad(corners, (-1, -1), (2, 2)), st_texture(n), **wraps), CAMERA)
    st = pixel_st(corners, (-1, -1), (2, 2))
    x, other = st[..., axis], st[..., 1 - axis]
    away = (np.abs(x - np.round(x)) > 1.0 / n) & (np.abs(other - np.round(other)) > 1.0 / n)
    away &= (other > 0) & (other < 1)  # the other axis inside its texture: alpha 1 there
    expected = _ramp_along(wrap, x, n)
    error = np.abs(rgba[..., axis] - expected)[away]
    print(f"{wrap} along {'uv'[axis]}: max error {error.max():.2e} over {away.sum()} pixels")
    assert away.sum() > 1500
    # off by the filter's fixed-point weights: llvmpipe's bilinear is good to a few hundredths
    # of a texel (measured at most 0.040 texel, 0.0050 of the ramp's 8 texels)
    assert error.max() * n < 0.06
    outside = away & ((x < 0) | (x > 1))
    if wrap == "black":  # transparent black: no coverage where the texture is not
        assert np.all(rgba[..., 3][outside] == 0)
    else:
        assert np.allclose(rgba[..., 3][outside], 1.0)


def test_auto_wrap_repeats_only_where_the_mesh_is_periodic(plane_shot, tmp_path):
    """The node's default: clamp on a patch (st 0 and 1 stay themselves at the border), so
    the border pixels of the plane read st near 0 and 1, not a blend of both."""
    texture = tmp_path / "st.exr"
    write_exr(texture, st_texture(16), ("R", "G", "B"), attributes={"oiio:ColorSpace": "data"})
    stage, _, camera = plane_shot
    clamp = _render_node(plane_shot, tmp_path, texture)
    repeat = _render_node(plane_shot, tmp_path, texture, wrap_u="repeat", wrap_v="repeat")
    corner = _at_st(clamp, camera, (0.005, 0.995))
    assert np.abs(corner[:2] - [1 / 32, 1 - 1 / 32]).max() < 0.01  # the edge texel's own value
    assert np.abs(_at_st(repeat, camera, (0.005, 0.995))[:2] - corner[:2]).max() > 0.1
    # a mesh marked periodic in u repeats u and clamps v
    stage.GetPrimAtPath("/Model/Mesh").CreateAttribute("celtex:periodicU", Sdf.ValueTypeNames.Bool).Set(True)
    stage.GetRootLayer().Save()
    periodic = _render_node(plane_shot, tmp_path, texture)
    pixel = _at_st(periodic, camera, (0.005, 0.995))
    assert np.allclose(pixel[:2], [_at_st(repeat, camera, (0.005, 0.995))[0], corner[1]], atol=1e-3)


def test_an_unknown_wrap_mode_is_refused():
    with pytest.raises(ValueError, match="wrap_u must be one of repeat, clamp, mirror, black, got 'tile'"):
        TexturedMesh(quad([(0, 0), (10, 10)], (0, 0), (1, 1)), st_texture(4), wrap_u="tile")
