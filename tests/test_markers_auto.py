"""``celtex markers auto``: drawing markers guessed from the model, snapped onto the ink (§4.4, §10)."""

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from scipy.spatial import cKDTree

from sample_shots import clear_markers, copy_sample_shot
from test_ball_shot import alpha_edge, make_shot

from celtex.graph.cache import Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import pull
from celtex.graph.shot import load_shot
from celtex.nodes import markers_layer as ml
from celtex.nodes.curves import MarkerCurve
from celtex.nodes.imageio import read_image
from celtex.nodes.markers_auto import auto_stroke


def ring_ink(shape=(120, 160), centre=(80.0, 60.0), radius=35.0, width=2.5, gap=None) -> np.ndarray:
    """Ink coverage of a drawn circle (a line ``width`` px wide); ``gap`` (a0, a1) radians left blank."""
    y, x = np.mgrid[:shape[0], :shape[1]] + 0.5
    r = np.hypot(x - centre[0], y - centre[1])
    ink = np.clip(width / 2 + 0.5 - np.abs(r - radius), 0.0, 1.0)
    if gap is not None:
        a = np.arctan2(y - centre[1], x - centre[0])
        ink[(a > gap[0]) & (a < gap[1])] = 0.0
    return ink


def circle_marker(centre=(80.0, 60.0), radius=30.0, n=12) -> MarkerCurve:
    t = np.arange(n) / n * 2 * np.pi
    return MarkerCurve(label="silhouette", closed=True,
                       xy=np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], axis=1))


def test_a_model_marker_5_px_inside_a_drawn_circle_snaps_onto_it_all_round():
    guess = auto_stroke(ring_ink(), circle_marker(radius=30.0))  # control polygon radius: the curve lies inside
    r = np.hypot(guess.xy[:, 0] - 80.0, guess.xy[:, 1] - 60.0)
    assert guess.closed and guess.found == 1.0
    assert np.abs(r - 35.0).max() < 1.0  # measured 0.49 px: on the line's centre
    curve_r = np.hypot(*(circle_marker().sample(400) - [80.0, 60.0]).T).mean()
    assert abs(guess.mean_shift - (35.0 - curve_r)) < 0.7  # measured |6.24 - 6.34| = 0.10 px


def test_where_the_ink_stops_only_the_stretch_on_ink_is_kept_and_the_share_says_so():
    guess = auto_stroke(ring_ink(gap=(0.0, np.pi / 2)), circle_marker(radius=33.0), reach=(1.0,))
    assert not guess.closed
    assert 0.65 < guess.found < 0.85  # a quarter of the circle blank: measured 0.80
    angles = np.arctan2(guess.xy[:, 1] - 60.0, guess.xy[:, 0] - 80.0)
    assert not np.any((angles > 0.15) & (angles < np.pi / 2 - 0.15))  # nothing kept on the blank quarter


def test_no_ink_near_the_marker_gives_no_stroke():
    assert auto_stroke(np.zeros((120, 160)), circle_marker()) is None


# ------------------------------------------------------------------------ on the ball shot

@pytest.fixture
def bare_ball(tmp_path) -> Path:
    """A copy of the ball shot whose markers.usda has no strokes and no pairs."""
    return clear_markers(copy_sample_shot("ball", tmp_path))


def _edge_distances(shot: Path) -> list[float]:
    """Per frame, the mean distance (px) of the render's alpha = 0.5 edge to the designed outline."""
    loaded = load_shot(shot)
    cache = Cache(loaded.cache_dir)
    out = []
    for frame in loaded.frames:
        entries, _ = pull(loaded, frame, cache, ["/Graph/Render"])
        edge = alpha_edge(read_image(entries["/Graph/Render"].files["beauty"]).channel("A"))
        out.append(float(cKDTree(make_shot.outline(frame, n=4000)).query(edge)[0].mean()))
    return out


def test_auto_rebuilds_a_stroke_and_pair_per_frame_whose_render_sits_on_the_designed_outline(bare_ball, capsys):
    assert main(["markers", "auto", str(bare_ball)]) == 0
    out = capsys.readouterr().out
    assert out.count("wrote /Markers/Strokes/auto_silhouette_0") == 12, out
    assert (bare_ball.parent / "markers.usda.bak").exists()
    stage = Usd.Stage.Open(str(bare_ball.parent / "markers.usda"))
    stroke = stage.GetPrimAtPath("/Markers/Strokes/auto_silhouette_0")
    for frame in range(1, 13):
        assert [p.name for p in ml.read_pairs(stage, "/Markers/Pairs", frame)] == ["auto_silhouette_0"]
        confidence, shift = ml.read_auto_marks(stroke, frame)
        assert confidence == 1.0 and 0.0 < shift < 10.0  # measured 0.56-8.15 px (the sphere vs the squash)
    assert ml.origin_of(stroke) == "auto" and ml.origin_of(stage.GetPrimAtPath("/Markers/Pairs/auto_silhouette_0")) == "auto"

    assert main(["render", str(bare_ball), "--quiet"]) == 0
    distances = _edge_distances(bare_ball)
    print("mean distance of the alpha edge to the designed outline per frame (px):", np.round(distances, 3))
    assert max(distances) < 1.0, distances  # the bound; measured 0.16-0.27 px over frames 1-12


def test_a_hand_drawn_stroke_survives_auto_and_is_replaced_with_replace(tmp_path, capsys):
    shot = copy_sample_shot("ball", tmp_path)
    markers = shot.parent / "markers.usda"
    before = markers.read_text()
    assert main(["markers", "auto", str(shot), "--frames", "1-2"]) == 0
    out = capsys.readouterr().out
    assert (shot.parent / "markers.usda.bak").read_text() == before  # the backup is the file as it was
    assert out.count("skipped, authored by hand (/Markers/Pairs/outline)") == 2, out
    stage = Usd.Stage.Open(str(markers))
    assert not stage.GetPrimAtPath("/Markers/Strokes/auto_silhouette_0")
    assert [p.name for p in ml.read_pairs(stage, "/Markers/Pairs", 1)] == ["outline"]
    hand_points = UsdGeom.BasisCurves.Get(stage, "/Markers/Strokes/outline").GetPointsAttr().Get(1)

    assert main(["markers", "auto", str(shot), "--frames", "2", "--replace"]) == 0
    assert "frame 2: silhouette:0: wrote" in capsys.readouterr().out
    stage = Usd.Stage.Open(str(markers))
    assert [p.name for p in ml.read_pairs(stage, "/Markers/Pairs", 2)] == ["auto_silhouette_0"]
    for frame in (1, 3, 12):  # the other frames keep the hand-made pair, and no auto one
        assert [p.name for p in ml.read_pairs(stage, "/Markers/Pairs", frame)] == ["outline"]
    assert UsdGeom.BasisCurves.Get(stage, "/Markers/Strokes/outline").GetPointsAttr().Get(1) == hand_points
    assert main(["render", str(shot), "--frames", "1-3", "--quiet"]) == 0


def test_a_markers_file_changed_on_disk_since_it_was_read_is_not_overwritten(tmp_path):
    path = tmp_path / "markers.usda"
    path.write_text('#usda 1.0\ndef Scope "Markers"\n{\n    def "Strokes"\n    {\n    }\n}\n')
    stage, stamp = ml.open_markers_file(path)
    stage.DefinePrim("/Markers/Pairs")
    path.write_text('#usda 1.0\ndef Scope "Markers"\n{\n    def "Other"\n    {\n    }\n}\n')
    with pytest.raises(OSError, match="changed on disk"):
        ml.save_markers_file(stage, path, stamp)
    assert "Other" in path.read_text() and not (tmp_path / "markers.usda.bak").exists()


def test_a_bad_selector_is_refused_naming_it(bare_ball, capsys):
    assert main(["markers", "auto", str(bare_ball), "--select", "silhouette:0,nose"]) == 2
    assert "--select: nose is no model marker selector" in capsys.readouterr().err


def test_the_arm_shot_on_real_line_art_renders_from_auto_markers_alone(tmp_path):
    shot = copy_sample_shot("arm", tmp_path)
    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    for frame in (1, 2, 3):
        pairs = ml.read_pairs(stage, "/Markers/Pairs", frame)
        assert len(pairs) == 4 and all(ml.origin_of(stage.GetPrimAtPath(p.path)) == "auto" for p in pairs)
    strokes = stage.GetPrimAtPath("/Markers/Strokes").GetChildren()
    assert strokes and all(ml.origin_of(s) == "auto" for s in strokes)  # none drawn by hand
    assert main(["render", str(shot), "--quiet"]) == 0
