"""``celtex markers carry``: a key frame's strokes and pairs moved to the other frames by the
model markers' motion and snapped onto each frame's ink (paper §10, frame-to-frame coherence)."""

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from scipy.spatial import cKDTree

from sample_shots import clear_markers, copy_sample_shot
from test_markers_auto import _edge_distances

from celtex.graph.cli import main
from celtex.nodes import markers_layer as ml
from celtex.nodes.curves import MarkerCurve
from celtex.nodes.markers_carry import carry_points, corresponding_marker, match_samples, piece_on


def circle(centre, radius, n=400, start=0.0, direction=1):
    t = start + direction * np.arange(n) / n * 2 * np.pi
    return np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], axis=1)


# ------------------------------------------------------------------------------ the maths

@pytest.mark.parametrize("direction", [1, -1])
def test_samples_of_a_moved_loop_are_matched_whatever_its_start_and_direction(direction):
    before = circle((0.0, 0.0), 30.0) * [1.0, 0.6]  # an ellipse: every start is told apart
    after = circle((0.0, 0.0), 30.0, start=1.3, direction=direction) * [1.0, 0.6] + [200.0, -50.0]
    order = match_samples(before, after, closed=True)
    assert np.abs(after[order] - [200.0, -50.0] - before).max() < 0.3  # measured 0.11 px (400 samples round 153 px: 0.4 px apart)


def test_an_open_curve_read_the_other_way_is_matched_reversed():
    before = np.stack([np.linspace(0, 100, 201), 0.002 * np.linspace(0, 100, 201) ** 2], axis=1)
    after = before[::-1] + [5.0, 40.0]
    assert np.array_equal(match_samples(before, after, closed=False), np.arange(201)[::-1])


def test_a_stroke_keeps_its_offset_from_a_moving_marker_in_the_curve_s_own_frame():
    """A stroke 4 px outside a circle of radius 30 whose centre moves and which grows to 45:
    carried, it lies 4 px outside the new circle; laid on (across = 0), on it."""
    stroke = circle((100.0, 100.0), 34.0, n=24)
    carried = carry_points(stroke, circle((100.0, 100.0), 30.0), circle((250.0, 80.0), 45.0, start=2.0), closed=True)
    radius = np.hypot(*(carried - [250.0, 80.0]).T)
    assert np.abs(radius - 49.0).max() < 0.1  # measured 0.001 px
    angles = np.arctan2(*(carried - [250.0, 80.0]).T[::-1]), np.arctan2(*(stroke - [100.0, 100.0]).T[::-1])
    assert np.abs(np.angle(np.exp(1j * (angles[0] - angles[1])))).max() < 0.02  # same place round: measured 0.002 rad
    laid = carry_points(stroke, circle((100.0, 100.0), 30.0), circle((250.0, 80.0), 45.0), closed=True, across=0.0)
    assert np.abs(np.hypot(*(laid - [250.0, 80.0]).T) - 45.0).max() < 0.1


def test_a_stroke_reaching_past_a_border_s_end_reaches_past_it_as_far():
    line = np.stack([np.linspace(0, 100, 101), np.zeros(101)], axis=1)
    moved = np.stack([np.full(101, 300.0), np.linspace(0, 100, 101)], axis=1)  # turned 90°, moved
    carried = carry_points(np.array([[50.0, 3.0], [106.0, 0.0]]), line, moved, closed=False)
    assert np.allclose(carried, [[297.0, 50.0], [300.0, 106.0]], atol=0.3)  # normal turned with the curve


def _border(v0, v1, x0, label="border:u0"):
    v = np.linspace(v0, v1, 6)
    return MarkerCurve(label=label, closed=False, xy=np.stack([np.full(6, x0), 300 * v], axis=1),
                       st=np.stack([np.zeros(6), v], axis=1))


def test_the_marker_on_another_frame_is_the_one_nearest_on_the_surface_not_the_same_rank():
    key = _border(0.55, 0.85, 100.0)
    other = [_border(0.0, 0.45, 90.0), _border(0.5, 0.9, 120.0), _border(0.5, 0.9, 10.0, label="border:u1")]
    selector, marker, distance = corresponding_marker(key, other)
    assert selector == "border:u0:1" and marker is other[1] and distance < 0.01  # the shorter piece: the same part
    assert corresponding_marker(_border(0.0, 0.2, 0.0), [other[1]]) is None  # 0.4 away in v: none is it
    fragment = _border(0.8, 0.84, 120.0)  # a piece of the key's border, the rest hidden on the frame
    assert corresponding_marker(key, [fragment, other[0]])[1] is fragment


def test_where_only_a_piece_of_the_key_s_border_shows_only_the_stroke_along_it_is_carried():
    key, piece = _border(0.2, 0.8, 100.0), _border(0.5, 0.65, 140.0)  # v 0.5-0.65 of 0.2-0.8 visible
    lo, hi = piece_on(key, piece, n=601)
    v = key.evaluate_st(np.linspace(0.0, 1.0, 601))[:, 1]
    assert abs(v[lo] - 0.5) < 0.002 and abs(v[hi] - 0.65) < 0.002  # measured 0.0000, 0.0002
    assert piece_on(piece, key) is None and piece_on(key, key) is None  # it holds the marker, or is it


def test_two_key_pieces_that_are_one_marker_on_the_frame_give_it_to_the_piece_covering_most_of_it():
    """A side border seen in two pieces on the key (floor, head) and in one on the frame: one
    stroke pairs it there, the floor piece's (the longer stretch of it), not both."""
    from celtex.nodes.markers_carry import _Carried, _claims

    floor, head, whole = _border(0.0, 0.45, 100.0), _border(0.5, 0.9, 100.0), _border(0.0, 0.9, 100.0)
    items = [_Carried(name, f"/S/{name}", np.zeros((2, 2)), False,
                      [(ml.PairSpec(name, selector, name, 1.0, f"/P/{name}"), marker)])
             for name, selector, marker in (("left", "border:u0:0", floor), ("left_head", "border:u0:1", head))]
    claims = _claims(items, [whole], (False, False))
    assert claims["left"][0][:2] == ("border:u0:0", whole) and claims["left_head"] == [None]


# ------------------------------------------------------------------------ on the ball shot

def _stroke(shot: Path):
    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    return stage, UsdGeom.BasisCurves.Get(stage, "/Markers/Strokes/outline")


@pytest.fixture
def keyed_ball(tmp_path) -> Path:
    """The ball shot with its hand-drawn outline kept on frame 1 (the key) and frame 5 (a hand
    stroke on a non-key frame) only."""
    shot = copy_sample_shot("ball", tmp_path)
    stage, stroke = _stroke(shot)
    for frame in range(1, 13):
        if frame not in (1, 5):
            ml.set_stroke_points(stroke, frame, [])
    stage.GetRootLayer().Save()
    return shot


def test_carry_moves_the_key_s_stroke_to_every_frame_and_the_render_sits_on_the_designed_outline(keyed_ball, capsys):
    _, stroke = _stroke(keyed_ball)
    hand_5 = stroke.GetPointsAttr().Get(5)
    assert main(["markers", "carry", str(keyed_ball), "--from", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count("stroke /Markers/Strokes/outline: carried from frame 1") == 10, out
    assert "frame 5: stroke /Markers/Strokes/outline: drawn or edited by hand there (a key); kept" in out
    stage, stroke = _stroke(keyed_ball)
    assert stroke.GetPointsAttr().Get(5) == hand_5  # the hand stroke survives
    for frame in range(1, 13):
        origin, key = ml.frame_origin(stroke.GetPrim(), frame)
        assert (origin, key) == ((ml.HAND, frame) if frame in (1, 5) else (ml.CARRIED, 1)), frame
        assert [p.name for p in ml.read_pairs(stage, "/Markers/Pairs", frame)] == ["outline"]

    assert main(["render", str(keyed_ball), "--quiet"]) == 0
    for frame, made in ((3, "carried from frame 1"), (5, "by hand")):
        capsys.readouterr()
        assert main(["markers", "list", str(keyed_ball), "--frame", str(frame)]) == 0
        (line,) = [t for t in capsys.readouterr().out.splitlines() if t.strip().startswith("outline ")]
        assert line.endswith(f"; {made}"), line
    distances = _edge_distances(keyed_ball)
    print("mean distance of the alpha edge to the designed outline per frame (px):", np.round(distances, 3))
    assert max(distances) < 1.0, distances  # the bound; measured 0.14-0.26 px over frames 1-12


def test_a_carried_frame_edited_by_hand_becomes_a_key_and_only_replace_overwrites_it(keyed_ball, capsys):
    assert main(["markers", "carry", str(keyed_ball), "--from", "1", "--to", "2-3"]) == 0
    stage, stroke = _stroke(keyed_ball)
    edited = np.asarray(stroke.GetPointsAttr().Get(3), float)[:, :2] + [1.0, 0.0]  # the artist nudges frame 3
    ml.set_stroke_points(stroke, 3, edited)
    stage.GetRootLayer().Save()
    capsys.readouterr()

    assert main(["markers", "carry", str(keyed_ball), "--from", "1", "--to", "2-3"]) == 0
    out = capsys.readouterr().out
    assert "frame 3: stroke /Markers/Strokes/outline: drawn or edited by hand there (a key); kept" in out, out
    assert "frame 2: stroke /Markers/Strokes/outline: carried from frame 1" in out
    stage, stroke = _stroke(keyed_ball)
    assert np.allclose(np.asarray(stroke.GetPointsAttr().Get(3))[:, :2], edited, atol=1e-4)
    assert ml.frame_origin(stroke.GetPrim(), 3) == (ml.HAND, 3)

    assert main(["markers", "carry", str(keyed_ball), "--from", "1", "--to", "3", "--replace"]) == 0
    stage, stroke = _stroke(keyed_ball)
    assert ml.frame_origin(stroke.GetPrim(), 3) == (ml.CARRIED, 1)
    assert not np.allclose(np.asarray(stroke.GetPointsAttr().Get(3))[:, :2], edited, atol=1e-4)


def test_a_key_frame_outside_the_shot_or_without_strokes_is_refused_naming_it_and_the_file(keyed_ball, capsys):
    markers = keyed_ball.parent / "markers.usda"
    before = markers.read_bytes()
    assert main(["markers", "carry", str(keyed_ball), "--from", "40"]) == 2
    err = capsys.readouterr().err
    assert "--from 40: no frame 40 in the shot (frames 1-12)" in err and str(markers) in err, err
    assert main(["markers", "carry", str(keyed_ball), "--from", "2"]) == 2
    err = capsys.readouterr().err
    assert "frame 2 has no key stroke with a pair to carry under /Markers/Strokes" in err and str(markers) in err, err
    assert markers.read_bytes() == before and not (keyed_ball.parent / "markers.usda.bak").exists()


def test_a_stroke_carried_from_an_auto_guess_follows_the_marker_when_nothing_is_hand_made(tmp_path, capsys):
    """From a bare ball: auto on frame 1 only, carried to frames 2-4: the stroke is auto's
    (its origin stays auto), each carried frame sits on that frame's drawn outline."""
    from test_markers_auto import make_shot

    shot = clear_markers(copy_sample_shot("ball", tmp_path))
    assert main(["markers", "auto", str(shot), "--frames", "1"]) == 0
    assert main(["markers", "carry", str(shot), "--from", "1", "--to", "2-4"]) == 0
    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    stroke = stage.GetPrimAtPath("/Markers/Strokes/auto_silhouette_0")
    assert ml.origin_of(stroke) == "auto" and ml.frame_origin(stroke, 1) == (ml.AUTO, 1)
    for frame in (2, 3, 4):
        assert ml.frame_origin(stroke, frame) == (ml.CARRIED, 1)
        xy = np.asarray(UsdGeom.BasisCurves(stroke).GetPointsAttr().Get(frame), float)[:, :2]
        off = cKDTree(make_shot.outline(frame, n=4000)).query(xy)[0]
        assert off.mean() < 1.0, (frame, off.mean())  # on the drawn line: measured 0.18-0.21 px
    assert [p.name for p in ml.read_pairs(stage, "/Markers/Pairs", 5)] == []  # not carried there: no pair


def test_a_carried_stroke_displaces_a_tool_s_guess_on_its_marker_but_never_a_hand_made_pair(tmp_path, capsys):
    """auto guessed frames 1-3; the artist drew the outline on frame 1 instead (auto's pair
    switched off there) and corrected auto's stroke on frame 3. Carried to 2-3: on frame 2 the
    carried outline takes silhouette:0 and auto's guess steps aside; frame 3 keeps the artist's."""
    from test_markers_auto import make_shot

    shot = copy_sample_shot("ball", tmp_path)
    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    hand_1 = np.asarray(UsdGeom.BasisCurves.Get(stage, "/Markers/Strokes/outline").GetPointsAttr().Get(1))[:, :2]
    clear_markers(shot)
    assert main(["markers", "auto", str(shot), "--frames", "1-3"]) == 0
    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    frames = list(range(1, 13))
    auto_stroke = UsdGeom.BasisCurves.Get(stage, "/Markers/Strokes/auto_silhouette_0")
    ml.set_stroke_points(auto_stroke, 3, np.asarray(auto_stroke.GetPointsAttr().Get(3))[:, :2] + [0.5, 0.0])
    ml.set_pair_active(stage.GetPrimAtPath("/Markers/Pairs/auto_silhouette_0"), 1, False, frames)
    outline = ml.define_stroke(stage, "/Markers/Strokes/outline", closed=True)
    ml.clear_stroke_frames(outline, frames)
    ml.set_stroke_points(outline, 1, hand_1)
    pair = ml.define_pair(stage, "/Markers/Pairs/outline", drawing="/Markers/Strokes/outline", model="silhouette:0")
    for f in frames:
        ml.set_pair_active(pair, f, f == 1, frames)
    stage.GetRootLayer().Save()
    capsys.readouterr()

    assert main(["markers", "carry", str(shot), "--from", "1", "--to", "2-3"]) == 0
    out = capsys.readouterr().out
    assert "switched off /Markers/Pairs/auto_silhouette_0 there" in out, out
    assert ("frame 3: stroke /Markers/Strokes/outline: not carried from frame 1: silhouette:0 is paired by hand "
            "there (/Markers/Pairs/auto_silhouette_0)") in out, out
    stage = Usd.Stage.Open(str(shot.parent / "markers.usda"))
    assert [p.name for p in ml.read_pairs(stage, "/Markers/Pairs", 2)] == ["outline"]
    assert [p.name for p in ml.read_pairs(stage, "/Markers/Pairs", 3)] == ["auto_silhouette_0"]
    carried = np.asarray(UsdGeom.BasisCurves.Get(stage, "/Markers/Strokes/outline").GetPointsAttr().Get(2))[:, :2]
    assert cKDTree(make_shot.outline(2, n=4000)).query(carried)[0].mean() < 1.0  # on frame 2's line
