"""Texture acquisition (nodes/acquire.py, paper §9.3): a photograph of a textured, bent sheet
read back through the model gives the texture that was put on it, and holes where the
photograph does not see the surface."""

import numpy as np
from scipy.spatial import cKDTree
from test_stmap import smooth_texture

from celtex.nodes.acquire import acquire_texture
from celtex.nodes.camera import look_at_camera
from celtex.nodes.mesh import bent_sheet
from celtex.nodes.render import TexturedMesh, render_textured
from celtex.nodes.uv_render import render_uv_image

CAMERA = look_at_camera((0.9, 1.3, 4.4), (0.0, 0.35, 0.0), vertical_fov_deg=40.0, width=320, height=240)


def photograph(sheet, texture):
    rgba, _ = render_textured(TexturedMesh(sheet, texture, wrap_u="clamp", wrap_v="clamp"), CAMERA)
    straight = np.where(rgba[..., 3:] > 0, rgba[..., :3] / np.maximum(rgba[..., 3:], 1e-9), 0.0)
    return straight


def test_the_texture_comes_back_where_the_photograph_sees_it_and_holes_are_left_elsewhere():
    sheet = bent_sheet(2.0, 3.0, 1.0, 40, 150, curl_turns=1.125)  # its roll hides part of itself
    texture = smooth_texture(128)
    acquired = acquire_texture(photograph(sheet, texture), sheet, CAMERA, 128, 128)
    seen = acquired[..., 3] > 0
    error = np.abs(acquired[..., :3] - texture)[seen]
    # measured: mean 0.0025, p95 0.0009 on colours 0.1 to 0.9 (rendering and reading back
    # each filter once; the mean is the few texels seen on the outline, up to 0.40 off, where a
    # photograph's pixel is part background)
    assert error.mean() < 0.005 and np.percentile(error, 95) < 0.003, (error.mean(), np.percentile(error, 95))
    # a texel is acquired only where the photograph shows its st: compared with every st the
    # uv-image of the sheet shows (an independent visibility), measured: within 1.67 texels
    uv = render_uv_image(sheet, CAMERA)
    shown = np.column_stack([uv["u"][uv["id"] > 0], uv["v"][uv["id"] > 0]])
    rows, cols = np.nonzero(seen)
    st = np.column_stack([(cols + 0.5) / 128, 1.0 - (rows + 0.5) / 128])
    assert cKDTree(shown).query(st)[0].max() < 2.5 / 128
    hidden = ~seen
    rows, cols = np.nonzero(hidden)
    st_hidden = np.column_stack([(cols + 0.5) / 128, 1.0 - (rows + 0.5) / 128])
    # the roll hides 25 % of the sheet; what is hidden lies a median 5.9 texels from anything shown
    assert 0.1 < hidden.mean() < 0.5 and np.median(cKDTree(shown).query(st_hidden)[0]) > 3.0 / 128
    assert not acquired[hidden].any()


ACQUIRE_LAYER = """#usda 1.0
(
    defaultPrim = "Graph"
    metersPerUnit = 0.01
    upAxis = "Y"
)

over "Graph"
{
    def CeltexAcquire "Acquire"
    {
        uniform token node:type = "acquire"
        uniform int node:typeVersion = 1
        token inputs:mesh.connect = </Graph/Warp.outputs:mesh>
        rel inputs:model = </Model/Mesh>
        rel inputs:camera = </Camera>
        asset inputs:photo = @PHOTO@
        int inputs:width = 256
        int inputs:height = 128
        token outputs:texture
    }
}
"""


def add_acquire(shot, photo: str) -> None:
    """Add an acquire node reading ``photo`` (relative to the shot) to a shot copy, as a user
    would: a layer with the node, sublayered first."""
    from pxr import Sdf

    (shot.parent / "acquire.usda").write_text(ACQUIRE_LAYER.replace("PHOTO", photo))
    layer = Sdf.Layer.FindOrOpen(str(shot))
    layer.subLayerPaths.insert(0, "./acquire.usda")
    layer.Save()


def test_celtex_acquire_reads_the_ball_s_texture_back_from_a_picture_of_the_warped_ball(tmp_path):
    from sample_shots import add_output, copy_sample_shot

    from celtex.graph.cli import main
    from celtex.nodes.colour import to_scene_linear
    from celtex.nodes.imageio import read_image, write_exr

    shot = copy_sample_shot("ball", tmp_path)
    add_output(shot, "Beauty", "/Graph/Render.outputs:beauty", "render/beauty.####.exr")
    assert main(["render", str(shot), "--frames", "5", "--quiet"]) == 0
    beauty = read_image(shot.parent / "render" / "beauty.0005.exr")
    alpha = beauty.channel("A")[..., None]
    straight = np.where(alpha > 0, beauty.pixels[..., :3] / np.maximum(alpha, 1e-9), 0.18)  # over grey
    write_exr(shot.parent / "photo.exr", straight, ("R", "G", "B"), attributes={"oiio:ColorSpace": "ACEScg"})
    add_acquire(shot, "./photo.exr")
    out = tmp_path / "acquired.exr"
    assert main(["acquire", str(shot), "--frame", "5", "-o", str(out)]) == 0
    acquired = read_image(out).pixels
    seen = acquired[..., 3] > 0
    texture = to_scene_linear(read_image(shot.parent / "texture.png").pixels[..., :3], "sRGB Encoded Rec.709 (sRGB)")
    rows = (np.arange(128) + 0.5) * texture.shape[0] / 128
    cols = (np.arange(256) + 0.5) * texture.shape[1] / 256
    truth = texture[rows.astype(int)][:, cols.astype(int)]
    error = np.abs(acquired[..., :3] - truth)[seen]
    # measured: the ball shows 42 % of its texture; median error 0.0087, p95 0.15 (the stripes'
    # edges, filtered by the render and again by the read-back, and the nearest-texel truth)
    assert 0.3 < seen.mean() < 0.55 and np.median(error) < 0.02, (seen.mean(), np.median(error))
    assert not acquired[~seen].any()
