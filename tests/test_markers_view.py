"""Seeing the markers before pairing: ``celtex markers list|preview`` on the ball, with and
without pairs, and the contact row drawn where the warp cannot run.

The truth is the silhouette stage's own output (its pixel chains, read from the cache entry
the render uses), not the markers the commands print.
"""

import re
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd
from scipy.spatial import ConvexHull

from sample_shots import copy_sample_shot

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import make_plan
from celtex.graph.shot import load_shot
from celtex.nodes.imageio import read_image
from celtex.nodes.markers_layer import define_pair, read_chain_layer

FRAME = 3
ROW = re.compile(r"^  (\S+) +(\S+(?: \S = \S)?) +(open|closed) +([\d.]+)  \(([\d.]+), ([\d.]+)\)-\(([\d.]+), ([\d.]+)\)", re.M)


@pytest.fixture
def ball(tmp_path) -> Path:
    return copy_sample_shot("ball", tmp_path)


@pytest.fixture
def no_pairs(ball) -> Path:
    """The ball with its one marker pair removed: nothing tells the warp what to pair."""
    markers = Usd.Stage.Open(str(ball.parent / "markers.usda"))
    markers.RemovePrim("/Markers/Pairs/outline")
    markers.GetRootLayer().Save()
    return ball


def silhouette_chains(shot: Path, frame: int):
    """The silhouette stage's chains of a frame, from its committed cache entry."""
    loaded = load_shot(shot, node_checks=False)
    cache = Cache(loaded.cache_dir)
    key = make_plan(loaded, [frame], cache).keys[frame]["/Graph/Silhouette"]
    return read_chain_layer(cache.lookup("silhouette", key).files["chains"])[0]


def markers_list(shot: Path, capsys, *extra) -> str:
    capsys.readouterr()
    assert main(["markers", "list", str(shot), "--frame", str(FRAME), *extra]) == 0
    return capsys.readouterr().out


def test_list_names_the_silhouette_as_the_warp_does_with_its_length_and_box(ball, capsys):
    out = markers_list(ball, capsys)
    rows = ROW.findall(out.split("strokes under")[0])
    (chain,) = [c for c in silhouette_chains(ball, FRAME) if len(c.xy) >= 12]  # what the fit keeps
    assert chain.label == "silhouette" and chain.closed
    assert [(r[0], r[1], r[2]) for r in rows] == [("silhouette:0", "silhouette", "closed")]
    length = float(rows[0][3])
    hull = ConvexHull(chain.xy)  # the ball's outline is convex: its hull's perimeter is its length
    print("listed length", length, "hull perimeter of the chain", hull.area)
    assert abs(length - hull.area) / hull.area < 0.03  # measured 1.1 % (the hull rides the staircase's outer corners)
    box = np.array(rows[0][4:], dtype=float)
    chain_box = np.concatenate([chain.xy.min(axis=0), chain.xy.max(axis=0)])
    print("box difference to the chain's (px)", box - chain_box)
    assert np.abs(box - chain_box).max() < 1.0  # measured 0.3 px: the fit stays within max_error = 1 px
    assert "pair 'outline': silhouette:0 <-> stroke 'outline' (weight 1) resolves" in out
    assert re.search(r"^  outline +closed +18 ", out, re.M)


def test_preview_draws_the_red_model_marker_where_the_silhouette_chain_is(ball, capsys, tmp_path):
    png = tmp_path / "preview.png"
    assert main(["markers", "preview", str(ball), "--frame", str(FRAME), "-o", str(png)]) == 0
    image = read_image(png).pixels[..., :3]
    assert image.shape[1] == 480 and image.shape[0] > 320  # the scan at its own pixels, a key strip below
    (chain,) = [c for c in silhouette_chains(ball, FRAME) if len(c.xy) >= 12]
    redness = image[..., 0] - np.maximum(image[..., 1], image[..., 2])

    def red_at(points):
        """Per point (a pixel corner): the reddest of the four pixels sharing it."""
        cols, rows = np.round(points).astype(int).T
        return np.max([redness[rows - dr, cols - dc] for dr in (0, 1) for dc in (0, 1)], axis=0)

    on = red_at(chain.xy)
    centre = chain.xy.mean(axis=0)
    outward = (chain.xy - centre) / np.linalg.norm(chain.xy - centre, axis=1, keepdims=True)
    off = red_at(chain.xy + 8 * outward)
    print("red on the chain", np.mean(on > 0.4), "8 px outside", np.mean(off > 0.4))
    assert np.mean(on > 0.4) > 0.85  # measured 0.93 (the selector's label box hides a little of it)
    assert np.mean(off > 0.4) < 0.1  # measured 0.03 (the label's red text)


def test_on_a_shot_with_no_pairs_list_and_preview_show_the_markers_and_why_the_warp_cannot_run(no_pairs, capsys, tmp_path):
    out = markers_list(no_pairs, capsys)
    assert [r[0] for r in ROW.findall(out)] == ["silhouette:0"]
    assert re.search(r"^  outline +closed +18 ", out, re.M)  # the stroke
    assert "no marker pairs under /Markers/Pairs: the warp cannot run on this frame" in out
    png = tmp_path / "preview.png"
    assert main(["markers", "preview", str(no_pairs), "--frame", str(FRAME), "-o", str(png)]) == 0
    assert "0 of 0 pairs resolve" in capsys.readouterr().out
    image = read_image(png).pixels[..., :3]
    assert np.sum(image[:320, :, 0] - np.maximum(image[:320, :, 1], image[:320, :, 2]) > 0.4) > 200  # measured 516 px


def test_a_pair_that_does_not_resolve_says_why(ball, capsys):
    markers = Usd.Stage.Open(str(ball.parent / "markers.usda"))
    define_pair(markers, "/Markers/Pairs/outline", model="border:u0", drawing="/Markers/Strokes/outline")
    markers.GetRootLayer().Save()
    out = markers_list(ball, capsys)
    assert ("pair 'outline': border:u0 <-> stroke 'outline' (weight 1) does not resolve: marker pair "
            "/Markers/Pairs/outline: no model marker 'border:u0' on frame 3") in out


def test_bad_frame_or_warp_node_is_a_usage_error(ball, capsys):
    assert main(["markers", "list", str(ball), "--frame", "99"]) == 2
    assert "outside the shot's range 1-12" in capsys.readouterr().err
    assert main(["markers", "list", str(ball), "--warp", "/Graph/Nothing"]) == 2
    assert "not a warp node of the shot (warp nodes: /Graph/Warp)" in capsys.readouterr().err


def newest_row(shot: Path) -> Path:
    """The contact row entry committed last (one frame is rendered at a time here)."""
    return max((shot.parent / ".celtex" / "cache" / "contact_row").glob("*.row.png"), key=lambda p: p.stat().st_mtime_ns)


def test_the_contact_row_is_drawn_where_the_warp_cannot_run_and_says_why(no_pairs, capsys):
    # a pair the load accepts (a well-formed selector) but the warp cannot resolve on this frame
    markers = Usd.Stage.Open(str(no_pairs.parent / "markers.usda"))
    define_pair(markers, "/Markers/Pairs/outline", model="border:u0", drawing="/Markers/Strokes/outline")
    markers.GetRootLayer().Save()
    assert main(["render", str(no_pairs), "--frames", str(FRAME), "--quiet"]) == 1
    assert "no model marker 'border:u0' on frame 3" in capsys.readouterr().err
    row = read_image(newest_row(no_pairs)).pixels[..., :3]
    panels = [row[:, i * 484:i * 484 + 480] for i in range(4)]
    ink = panels[0].mean(axis=2) < 0.5
    assert ink.sum() > 300  # the drawing is there (measured 763 px of ink)
    uv = panels[1]
    assert np.sum(uv[..., 0] - np.maximum(uv[..., 1], uv[..., 2]) > 0.5) > 100  # the red model marker (measured 487 px)
    assert np.median(panels[2]) == pytest.approx(0.92, abs=0.01)  # a card for the failure, not the grey of a render
    text = (panels[2][..., 0] > 0.5) & (panels[2][..., 1] < 0.35)  # the failure, in dark red words
    assert text.sum() > 200  # measured 970 px

    markers = Usd.Stage.Open(str(no_pairs.parent / "markers.usda"))  # paired right: the full row
    define_pair(markers, "/Markers/Pairs/outline", model="silhouette:0", drawing="/Markers/Strokes/outline")
    markers.GetRootLayer().Save()
    assert main(["render", str(no_pairs), "--frames", str(FRAME), "--quiet"]) == 0
    warped = read_image(newest_row(no_pairs)).pixels[..., :3][:, 2 * 484:2 * 484 + 480]
    assert np.median(warped) == pytest.approx(0.8, abs=0.01)  # the render's grey card, no failure card
    ball_pixels = (np.abs(warped - 0.8).max(axis=2) > 0.05).sum()
    print("textured pixels in the warped panel", ball_pixels)
    assert ball_pixels > 3000  # the textured ball, about pi 42^2 = 5500 px (measured 5600)


def test_list_shows_the_border_name_an_edge_on_silhouette_answers_to():
    """A border seen edge-on is a silhouette that pairs also find by the border's name: the
    list says so on the silhouette's row, with the name a pair would use."""
    from celtex.nodes.curves import MarkerCurve
    from celtex.nodes.markers_layer import border_aliases, model_selectors
    from celtex.nodes.markers_view import FrameView, LayerView, list_text

    def line(y, st, length):
        return MarkerCurve(label="silhouette", closed=False, xy=np.stack([np.linspace(0, length, 4), np.full(4, y)], 1),
                           st=np.tile(st, (4, 1)), P=np.zeros((4, 3)), texture_id=1)

    markers = [line(10, (0.5, 0.5), 60), line(20, (0.3, 0.01), 40)]  # the second lies on v = 0 all along
    layer = LayerView("/Graph/Warp", "", "/Markers/Pairs", "/Graph/Ghostbust", model_selectors(markers),
                      border_aliases(markers))
    view = FrameView(Path("shot.usda"), 1, (64, 64), None, {}, None, {}, {}, {}, [layer])
    rows = {m.group(1): line for line in list_text(view).splitlines() if (m := ROW.match(line + "\n"))}
    assert set(rows) == {"silhouette:0", "silhouette:1"}, list_text(view)
    assert "also" not in rows["silhouette:0"]
    assert rows["silhouette:1"].endswith("also border:v0:0 (a border seen edge-on)"), rows["silhouette:1"]
