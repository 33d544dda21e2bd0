"""The ST-map (nodes/aovs.py): st per pixel in a compositor's convention, and the proof that
a compositor's lookup through it gives celtex's own render back (issue 16)."""

import numpy as np
import OpenImageIO as oiio
from sample_shots import add_output, copy_sample_shot
from test_render import CAMERA, quad_at_pixels

from celtex.graph.cli import main
from celtex.nodes.camera import look_at_camera
from celtex.nodes.imageio import read_image
from celtex.nodes.mesh import uv_sphere
from celtex.nodes.render import TexturedMesh, render_textured
from celtex.nodes.aovs import st_map
from celtex.nodes.uv_render import render_uv_image


def test_the_map_holds_st_at_covered_centres_extends_it_over_the_edge_and_is_empty_elsewhere():
    x0, y0, x1, y1 = 20.4, 10.6, 100.5, 80.3
    quad = quad_at_pixels(CAMERA, [(x0, y0), (x1, y1)], 5.0)
    uv = render_uv_image(quad, CAMERA)
    alpha = render_textured(TexturedMesh(quad, np.ones((4, 4, 3), np.float32)), CAMERA)[0][..., 3]
    stmap = st_map(uv, alpha)
    rows, cols = np.mgrid[0:96, 0:128] + 0.5
    centre_in = (cols > x0) & (cols < x1) & (rows > y0) & (rows < y1)
    # the quad's st is affine in the image: s = (x - x0) / (x1 - x0), t = (y1 - y) / (y1 - y0)
    s, t = (cols - x0) / (x1 - x0), (y1 - rows) / (y1 - y0)
    assert np.abs(stmap[..., 0] - s)[centre_in].max() < 1e-4 and np.abs(stmap[..., 1] - t)[centre_in].max() < 1e-4
    # an edge pixel whose centre misses the quad: the nearest covered centre's st (one pixel in)
    edge = (alpha > 0) & ~centre_in
    assert edge.any()
    assert np.abs(stmap[..., 0] - np.clip(s, 0, 1))[edge].max() < 1.5 / (x1 - x0)
    assert np.abs(stmap[..., 1] - np.clip(t, 0, 1))[edge].max() < 1.5 / (y1 - y0)
    assert np.array_equal(stmap[..., 3], alpha) and not stmap[..., 2].any()
    assert not stmap[alpha == 0].any()


def smooth_texture(size: int = 256) -> np.ndarray:
    """A scene-linear texture that varies smoothly (no detail a filter could disagree about)."""
    y, x = (np.mgrid[0:size, 0:size] + 0.5) / size
    return np.stack([0.5 + 0.4 * np.sin(2 * np.pi * x), 0.5 + 0.4 * np.cos(2 * np.pi * y),
                     0.3 + 0.2 * np.sin(2 * np.pi * (x + y))], axis=-1).astype(np.float32)


def test_openimageio_st_warp_through_the_map_gives_celtex_s_render_back():
    camera = look_at_camera((0.4, 0.5, 3.2), (0, 0, 0), vertical_fov_deg=40, width=200, height=150)
    ball = uv_sphere(1.0, 64, 32)
    texture = smooth_texture()
    rgba, _ = render_textured(TexturedMesh(ball, texture, wrap_u="repeat", wrap_v="clamp"), camera)
    stmap = st_map(render_uv_image(ball, camera), rgba[..., 3])
    source, lookup = oiio.ImageBuf(np.ascontiguousarray(texture)), oiio.ImageBuf(np.ascontiguousarray(stmap))
    warped = oiio.ImageBufAlgo.st_warp(source, lookup, "triangle", flip_t=True, roi=lookup.roi).get_pixels(oiio.FLOAT)
    inside = rgba[..., 3] > 0.999
    straight = rgba[..., :3][inside] / rgba[..., 3:][inside]
    error = np.abs(warped[..., :3][inside] - straight)
    # measured on colours 0.1 to 0.9: mean 0.00087, p95 0.00022, max 0.26 at the u seam (where
    # st_warp's filter spans the jump from s = 1 to 0); t read from the top instead (no
    # flip_t) gives mean 0.069, p95 0.34
    assert error.mean() < 0.003 and np.percentile(error, 95) < 0.001, (error.mean(), np.percentile(error, 95))


def test_a_shot_delivers_the_map_of_its_render(tmp_path):
    shot = copy_sample_shot("ball", tmp_path)
    add_output(shot, "StMap", "/Graph/StMap.outputs:stmap", "render/ball_stmap.####.exr")
    add_output(shot, "Beauty", "/Graph/Render.outputs:beauty", "render/ball_beauty.####.exr")
    assert main(["render", str(shot), "--frames", "3", "--quiet"]) == 0
    stmap = read_image(shot.parent / "render" / "ball_stmap.0003.exr")
    beauty = read_image(shot.parent / "render" / "ball_beauty.0003.exr")
    assert stmap.channels == ("R", "G", "B", "A") and stmap.colourspace == "data"
    assert np.array_equal(stmap.channel("A"), beauty.channel("A"))
    covered = beauty.channel("A") > 0.999
    assert covered.sum() > 4000  # measured 5430 pixels the ball covers whole
    s, t = stmap.channel("R")[covered], stmap.channel("G")[covered]
    # measured: t spans 0.73 of the sphere's latitudes; s all of [0, 1] (the seam is in view)
    assert 0 <= s.min() and s.max() <= 1 and 0 <= t.min() and t.max() <= 1 and np.ptp(t) > 0.6, (np.ptp(s), np.ptp(t))
