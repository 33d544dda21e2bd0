"""The textured render (paper §3e, §7): texture placement, orientation, mattes, coverage, depth."""

import numpy as np
import pytest
from scipy import ndimage

from celtex.nodes.camera import look_at_camera
from celtex.nodes.mesh import TriMesh, grid_patch, mesh_from_usd
from celtex.nodes.render import TexturedMesh, render_textured


def ramp_texture(n: int = 64) -> np.ndarray:
    """R = s and G = t at every texel centre (row 0 is the top, t = 1): linear filtering keeps it."""
    s, row = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n)
    return np.stack([s, 1.0 - row, np.full_like(s, 0.25)], axis=2).astype(np.float32)


def quad_at_pixels(camera, corners_xy, depth) -> TriMesh:
    """A fronto-parallel quad whose corners project to image points (x0, y0), (x1, y1)."""
    (x0, y0), (x1, y1) = corners_xy
    xy = np.array([[x0, y1], [x1, y1], [x1, y0], [x0, y0]], float)  # st (0,0) bottom-left
    points = camera.unproject(xy, np.full(4, depth))
    st = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    return TriMesh(points, [[0, 1, 2], [0, 2, 3]], st, [0, 0], np.arange(4))


CAMERA = look_at_camera((0, 0, 4), (0, 0, 0), vertical_fov_deg=40, width=128, height=96)


def test_texture_values_land_where_the_parameterization_says():
    patch = grid_patch(2.0, 2.0, 1, 1)
    rgba, depth = render_textured(TexturedMesh(patch, ramp_texture(), wrap_u="clamp", wrap_v="clamp"), CAMERA)
    assert rgba.shape == (96, 128, 4) and rgba.dtype == np.float32 and depth.dtype == np.float32
    cols, rows = np.meshgrid(np.arange(128) + 0.5, np.arange(96) + 0.5)
    xy = np.column_stack([cols.ravel(), rows.ravel()])
    world = CAMERA.unproject(xy, np.full(len(xy), 4.0))  # the plane z = 0 is at depth 4
    s, t = world[:, 0] / 2 + 0.5, world[:, 1] / 2 + 0.5
    interior = (s > 0.05) & (s < 0.95) & (t > 0.05) & (t < 0.95)
    assert interior.sum() > 3000
    pixels = rgba.reshape(-1, 4)[interior]
    # trilinear filtering and the box filter reproduce a linear ramp exactly; what is
    # left is the filter's fixed-point weights (llvmpipe: 8 bits, 1/256 texel = 6e-5)
    assert np.abs(pixels[:, 0] - s[interior]).max() < 1e-3  # s grows to the right
    assert np.abs(pixels[:, 1] - t[interior]).max() < 1e-3  # t grows upward
    assert np.allclose(pixels[:, 2:], [0.25, 1.0], atol=1e-5)
    assert np.allclose(depth.ravel()[interior], 4.0, rtol=1e-6)
    outside = (s < -0.05) | (s > 1.05) | (t < -0.05) | (t > 1.05)
    assert np.all(rgba.reshape(-1, 4)[outside] == 0) and np.all(depth.ravel()[outside] == np.inf)


def test_a_matte_sets_alpha_and_premultiplies():
    texture = ramp_texture(32)
    matte = np.full((32, 32), 0.5, np.float32)
    quad = quad_at_pixels(CAMERA, [(20, 10), (100, 80)], 5.0)
    rgba, _ = render_textured(TexturedMesh(quad, texture, matte, wrap_u="clamp", wrap_v="clamp"), CAMERA)
    opaque, _ = render_textured(TexturedMesh(quad, texture, wrap_u="clamp", wrap_v="clamp"), CAMERA)
    inner = (slice(14, 76), slice(24, 96))
    assert np.abs(rgba[inner][..., 3] - 0.5).max() <= 1 / 255
    assert np.allclose(rgba[inner][..., :3], 0.5 * opaque[inner][..., :3], atol=1e-5)
    # a 4th texture channel is a straight alpha, multiplied by the matte
    with_alpha = np.concatenate([texture, np.full((32, 32, 1), 0.5, np.float32)], axis=2)
    quarter, _ = render_textured(TexturedMesh(quad, with_alpha, matte, wrap_u="clamp", wrap_v="clamp"), CAMERA)
    assert np.abs(quarter[inner][..., 3] - 0.25).max() <= 1 / 255


def test_premultiplied_mipmaps_do_not_bleed_transparent_colour():
    # red where the matte is 0, green where it is 1: filtered colour at the matte's edge
    # must stay green (premultiplied), never pick up the invisible red
    texture = np.zeros((64, 64, 3), np.float32)
    texture[:, :32, 0] = 1.0
    texture[:, 32:, 1] = 1.0
    matte = np.zeros((64, 64), np.float32)
    matte[:, 32:] = 1.0
    quad = quad_at_pixels(CAMERA, [(40, 30), (56, 46)], 5.0)  # minified 4x: coarse mip levels
    rgba, _ = render_textured(TexturedMesh(quad, texture, matte, wrap_u="clamp", wrap_v="clamp"), CAMERA)
    assert rgba[..., 0].max() < 1e-6
    visible = rgba[..., 3] > 0.05
    assert np.allclose(rgba[visible][:, 1], rgba[visible][:, 3], atol=1e-5)  # straight G = 1


@pytest.mark.parametrize("s", [4, 8])
def test_edge_coverage_gives_fractional_alpha(s):
    x0, y0, x1, y1 = 10.3, 5.55, 60.8, 40.2
    quad = quad_at_pixels(CAMERA, [(x0, y0), (x1, y1)], 5.0)
    white = np.ones((4, 4, 3), np.float32)
    rgba, depth = render_textured(TexturedMesh(quad, white), CAMERA, supersample=s)
    # exact coverage of pixel [i, i+1) x [j, j+1) by the rectangle: product of overlaps
    overlap = lambda lo, hi, n: np.clip(np.minimum(np.arange(n) + 1, hi) - np.maximum(np.arange(n), lo), 0, 1)  # noqa: E731
    exact = overlap(y0, y1, 96)[:, None] * overlap(x0, x1, 128)[None, :]
    # counting s samples across an edge is off by at most 1/(2s) of the pixel per edge
    assert np.abs(rgba[..., 3] - exact).max() <= 2 * (0.5 / s) + 1e-6
    assert np.isclose(rgba[20, 10, 3], 0.7, atol=0.5 / s)
    assert np.allclose(rgba[..., :3], rgba[..., 3:], atol=1e-6)  # white, premultiplied
    assert np.all(np.isfinite(depth[exact > 0.5 / s])) and np.all(depth[exact == 0] == np.inf)


def test_slanted_edge_coverage_converges_with_supersampling():
    # a right triangle with its legs on pixel boundaries (x = 10, y = 90): only the
    # hypotenuse y = 7 + 0.83 (x - 10) cuts pixels
    corners = np.array([[10.0, 90.0], [110.0, 90.0], [10.0, 7.0]])
    triangle = TriMesh(CAMERA.unproject(corners, np.full(3, 5.0)), [[0, 1, 2]], np.zeros((3, 2)), [0], np.arange(3))
    layer = TexturedMesh(triangle, np.ones((2, 2, 3), np.float32))
    # reference: the covered length of each pixel's column segment, integrated over x
    # (midpoint rule, 256 points a pixel; exact but where the line crosses a corner)
    sub = 256
    x = (np.arange(128 * sub) + 0.5) / sub
    line = np.where((x > 10) & (x < 110), 7.0 + 0.83 * (x - 10.0), np.inf)
    rows = np.arange(96)[:, None]
    covered_length = np.clip(np.minimum(rows + 1, 90.0) - np.maximum(rows, line[None, :]), 0, 1)
    exact = covered_length.reshape(96, 128, sub).mean(axis=2)
    partial = (exact > 0) & (exact < 1)
    errors = {}
    for s in (2, 4, 8):
        alpha = render_textured(layer, CAMERA, supersample=s)[0][..., 3]
        errors[s] = np.abs(alpha - exact)[partial].mean()
        assert np.abs(alpha - exact).max() <= 1.0 / s
    # measured mean errors: 0.061 (s = 2), 0.020 (s = 4), 0.0054 (s = 8)
    assert errors[8] < errors[4] < errors[2] and errors[4] < 1 / 16 and errors[8] < 1 / 64, errors


def test_the_nearer_surface_wins_and_depth_is_the_nearest_sample():
    red = np.zeros((2, 2, 3), np.float32)
    red[..., 0] = 1
    blue = np.zeros((2, 2, 3), np.float32)
    blue[..., 2] = 1
    near = quad_at_pixels(CAMERA, [(30, 20), (70, 60)], 5.0)
    far = quad_at_pixels(CAMERA, [(50, 40), (100, 80)], 8.0)
    rgba, depth = render_textured([TexturedMesh(near, red), TexturedMesh(far, blue)], CAMERA)
    assert np.allclose(rgba[50, 60], [1, 0, 0, 1]) and np.isclose(depth[50, 60], 5.0, rtol=1e-6)
    assert np.allclose(rgba[70, 90], [0, 0, 1, 1]) and np.isclose(depth[70, 90], 8.0, rtol=1e-6)
    assert np.all(depth[:10] == np.inf)


def test_bad_input_is_refused():
    quad = quad_at_pixels(CAMERA, [(0, 0), (10, 10)], 5.0)
    with pytest.raises(ValueError, match="texture must be"):
        render_textured(TexturedMesh(quad, np.ones((4, 4, 2), np.float32)), CAMERA)
    with pytest.raises(ValueError, match="matte must be"):
        render_textured(TexturedMesh(quad, np.ones((4, 4, 3), np.float32), np.ones((3, 4))), CAMERA)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        render_textured(TexturedMesh(quad, np.ones((4, 4, 3), np.float32), np.full((4, 4), 2.0)), CAMERA)
    with pytest.raises(ValueError, match="supersample"):
        render_textured(TexturedMesh(quad, np.ones((4, 4, 3), np.float32)), CAMERA, supersample=0)


def dihedral(image):
    """The eight flips and transposes of a square image, the identity first."""
    out = []
    for flipped in (image, image.T):
        for k in range(4):
            out.append(np.rot90(flipped, k))
    return out


def test_texture_orientation_matches_the_texture_coordinate_test(testdata):
    import OpenImageIO as oiio
    from pxr import Usd

    folder = testdata / "usd/TextureCoordinateTest"
    screenshot = oiio.ImageBuf(str(folder / "screenshot/screenshot.png")).get_pixels(oiio.FLOAT)[..., :3]
    template = oiio.ImageBuf(str(folder / "TextureCoordinateTemplate.png")).get_pixels(oiio.FLOAT)
    texture = template[..., :3] * template[..., 3:]  # labelled marks on white (alpha 1 here)
    stage = Usd.Stage.Open(str(folder / "TextureCoordinateTest.usda"))
    names = ("TopLeft", "TopRight", "BottomLeft", "BottomRight")
    layers = [
        TexturedMesh(mesh_from_usd(stage.GetPrimAtPath(f"/Asset/Scenes/Scene/{n}Obj/{n}Mesh/submesh"), 0.0, st_primvar="st0"), texture)
        for n in names
    ]
    # rendered larger than the screenshot (300 px, quads 116 px) so thin label strokes survive
    camera = look_at_camera((0, 0, 6), (0, 0, 0), vertical_fov_deg=30, width=400, height=400)
    rgba, _ = render_textured(layers, camera)

    # Each quad's dark marks (checker corners, labels, crosses) against the screenshot's, in
    # the same quadrant: of the 8 flips/transposes of our quad, ours must match best.
    shot_quads, _ = ndimage.label(np.ptp(screenshot, axis=2) > 0.4)
    shot_boxes = [b for b in ndimage.find_objects(shot_quads) if (b[0].stop - b[0].start) > 60]
    my_boxes = ndimage.find_objects(ndimage.label(rgba[..., 3] > 0.5)[0])
    assert len(shot_boxes) == len(my_boxes) == 4
    for my_box in my_boxes:
        my_centre = [(sl.start + sl.stop) / 2 - 200 for sl in my_box]
        shot_box = next(b for b in shot_boxes if all(np.sign([(sl.start + sl.stop) / 2 - 150 for sl in b]) == np.sign(my_centre)))
        shot_dark = (screenshot[shot_box].mean(axis=2) < 0.25).astype(float)
        size = min(shot_dark.shape)
        mine = rgba[my_box][..., :3].mean(axis=2)
        mine = ndimage.zoom(mine, (size / mine.shape[0], size / mine.shape[1]), order=1)[:size, :size]
        # Compare blurred (a pixel or two of framing between renderers does not matter) and
        # less their mirror images about the diagonal through the quad's checkered corner:
        # the checkered strips are symmetric about it, so only the labels and crosses can
        # tell that mirror image apart.
        if np.sign(my_centre[0]) == np.sign(my_centre[1]):  # top left, bottom right
            mirror = np.transpose
        else:
            mirror = lambda b: np.rot90(b, 2).T  # noqa: E731
        antisymmetric = lambda dark: (lambda b: b - mirror(b))(ndimage.gaussian_filter(dark, 2.0))  # noqa: E731
        shot_dark = antisymmetric(shot_dark[:size, :size])
        my_dark = (mine < 0.5).astype(float)
        scores = [np.corrcoef(candidate.ravel(), shot_dark.ravel())[0, 1] for candidate in map(antisymmetric, dihedral(my_dark))]
        assert scores[0] > 0.8 and scores[0] > max(scores[1:]) + 0.5, (my_centre, np.round(scores, 2))


def test_rendering_in_bands_gives_the_same_image():
    triangle = TriMesh(
        CAMERA.unproject(np.array([[3.3, 92.1], [120.7, 80.2], [40.2, 2.9]]), np.array([4.0, 6.0, 9.0])),
        [[0, 1, 2]], [[0, 0], [1, 0], [0.5, 1]], [0], np.arange(3),
    )
    layers = [TexturedMesh(triangle, ramp_texture(64)), TexturedMesh(grid_patch(2.0, 2.0, 3, 3), ramp_texture(16)[::-1])]
    whole_rgba, whole_depth = render_textured(layers, CAMERA)
    # bands of 7 rows (96 is no multiple of 7): each through its own slice of the frustum
    band_rgba, band_depth = render_textured(layers, CAMERA, max_band_samples=128 * 16 * 7)
    # the same samples up to rounding: a sample on an edge may fall either way (1/s² of a pixel)
    assert np.abs(band_rgba - whole_rgba).max() <= 1 / 16 + 1e-4
    assert np.count_nonzero(np.abs(band_rgba - whole_rgba) > 1e-4) <= 10
    assert np.array_equal(np.isinf(band_depth), np.isinf(whole_depth))
    finite = np.isfinite(whole_depth)
    assert np.allclose(band_depth[finite], whole_depth[finite], rtol=1e-5)
