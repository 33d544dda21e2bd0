"""The fish sample shot end to end (paper §7, Figure 15): six layers sharing one drawing."""

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from celtex.graph.cli import main
from celtex.nodes.colour import to_scene_linear
from celtex.nodes.imageio import read_image
from sample_shots import SAMPLE_SHOTS, Distances, alpha_edge, copy_sample_shot, load_design

FISH = SAMPLE_SHOTS / "fish"
make_shot = load_design("fish")  # the shot's own design: the drawn body outline per frame

SRGB = "sRGB Encoded Rec.709 (sRGB)"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    """A copy of the fish shot with its first and last frames rendered from a clean cache."""
    shot = copy_sample_shot("fish", tmp_path_factory.mktemp("fish"))
    assert main(["render", str(shot), "--frames", "1,12", "--workers", "2", "--quiet"]) == 0
    return shot.parent


def test_first_and_last_frames_render_and_the_body_sits_on_that_frame_s_drawn_outline(rendered):
    """The body layer of each frame against the body outline designed for that frame, both
    ways, on the mean, the 95th percentile and the worst point."""
    scores = {}
    for frame in (1, 12):
        preview = read_image(rendered / "render" / f"fish.{frame:04d}.png")
        assert preview.pixels.shape == (320, 480, 4)
        body = read_image(rendered / "render" / "layers" / f"fish_body.{frame:04d}.exr")
        edge = alpha_edge(body.channel("A"))
        outline = make_shot.body_outline(frame, n=4000)
        scores[frame] = Distances.of(edge, outline), Distances.of(outline, edge)
        assert Distances.of(edge, make_shot.body_outline(13 - frame, n=4000)).p95 > 20  # the other frame's: off
    print("body layer's alpha edge -> drawn body outline, and back (px):",
          {f: tuple(map(str, s)) for f, s in scores.items()})
    for frame, (to_outline, to_edge) in scores.items():
        # measured: edge -> outline mean 0.37 / 0.30, p95 0.81 / 0.67, max 1.38 / 0.97 (frames 1 / 12);
        # outline -> edge mean 0.47 / 0.42, p95 0.88 / 0.74, max 1.40 / 1.02
        assert to_outline.within(0.9, 1.5, 2.5), (frame, str(to_outline))
        assert to_edge.within(0.9, 1.5, 2.5), (frame, str(to_edge))


def test_the_tail_fin_shows_the_plate_through_it_as_its_matte_says(rendered):
    frame = read_image(rendered / "render" / "fish.0012.exr")
    tail = read_image(rendered / "render" / "layers" / "fish_fin_tail.0012.exr")
    body = read_image(rendered / "render" / "layers" / "fish_body.0012.exr")
    art = read_image(FISH / "art" / "0012.png").pixels[..., :3]
    fin_texture = read_image(FISH / "fin.png").pixels
    plate = to_scene_linear(read_image(FISH / "plate.png").pixels[..., :3], SRGB)

    alpha = tail.channel("A")
    # Fin pixels well inside the fin (not its antialiased edge), off the body and 3 px from any ink.
    interior = ndimage.minimum_filter(alpha, size=5) > 0.05
    no_ink = ndimage.minimum_filter(art.min(axis=2), size=7) > 0.85
    chosen = interior & no_ink & (body.channel("A") == 0)
    assert chosen.sum() > 200, chosen.sum()

    a = alpha[chosen][:, None]
    fin_premult = np.stack([tail.channel(c)[chosen] for c in "RGB"], axis=1)
    result = np.stack([frame.channel(c)[chosen] for c in "RGB"], axis=1)
    behind = plate[chosen]
    # The matte: the fin is semi-transparent, its opacity within the painted matte's range.
    matte = fin_texture[..., 3]
    assert a.min() >= matte.min() - 0.02 and a.max() <= matte.max() + 0.02, (a.min(), a.max())
    assert a.max() < 0.9
    # The fin's own colour is the texture's (scene-linear), not the plate's.
    texture_linear = to_scene_linear(fin_texture[..., :3], SRGB).reshape(-1, 3)
    straight = fin_premult / a
    assert np.all(straight >= texture_linear.min(axis=0) - 0.02) and np.all(straight <= texture_linear.max(axis=0) + 0.02)
    # The frame is the fin over the plate: between the two, in proportion to the matte.
    over_error = np.abs(result - (fin_premult + (1 - a) * behind)).max()
    weight = np.sum((result - behind) * (straight - behind), axis=1) / np.sum((straight - behind) ** 2, axis=1)
    print("fin pixels:", len(a), "opacity", float(a.min()), "-", float(a.max()),
          "largest |weight - opacity|:", float(np.abs(weight - a[:, 0]).max()), "largest over error:", float(over_error))
    assert over_error < 1e-6  # measured 0: the same float32 arithmetic
    assert np.allclose(weight, a[:, 0], rtol=0, atol=1e-5)  # measured 1.2e-7
    assert np.percentile(np.linalg.norm(result - behind, axis=1), 50) > 0.02  # the fin visibly tints the plate


def test_the_nearer_layer_wins_where_layers_overlap(rendered):
    """The pectoral fin stands off the body toward the camera: where they overlap, the
    composite (ordered per pixel by depth) shows the semi-transparent fin over the body."""
    frame = read_image(rendered / "render" / "fish.0012.exr")
    layers = {name: read_image(rendered / "render" / "layers" / f"fish_{name}.0012.exr")
              for name in ("body", "fin_side")}
    art = read_image(FISH / "art" / "0012.png").pixels[..., :3]
    no_ink = ndimage.minimum_filter(art.min(axis=2), size=7) > 0.85
    rgba = {name: np.stack([image.channel(c) for c in "RGBA"], axis=-1) for name, image in layers.items()}
    result = np.stack([frame.channel(c) for c in "RGBA"], axis=-1)
    body_inside = ndimage.minimum_filter(rgba["body"][..., 3], size=3) > 0.999

    side = no_ink & body_inside & (ndimage.minimum_filter(rgba["fin_side"][..., 3], size=5) > 0.05)
    assert side.sum() > 100, side.sum()
    s, b = rgba["fin_side"][side], rgba["body"][side]
    over_error = np.abs(result[side] - (s + (1 - s[:, 3:]) * b)).max()
    print("fin over body: largest error", float(over_error))
    assert over_error < 1e-6  # the fin over the body; measured 0
    assert np.median(np.abs(result[side] - b)[:, :3].max(axis=1)) > 0.02  # and visibly so
