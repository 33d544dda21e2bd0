"""Frame lists (checked as ranges against the shot before anything is expanded) and
frame-numbered paths."""

import pytest

from celtex.graph.frames import FrameSpecError, frame_path, parse_frames, select_frames


def test_frame_lists():
    assert parse_frames("1-5,30-40x2") == [1, 2, 3, 4, 5, 30, 32, 34, 36, 38, 40]
    assert parse_frames("7") == [7]
    assert parse_frames("3-3, 1-2") == [1, 2, 3]
    assert select_frames("4-11x3", 1, 12) == [4, 7, 10]
    assert select_frames(None, 1, 12) == list(range(1, 13))


@pytest.mark.parametrize("bad, message", [
    ("", "empty frame list"), ("  ", "empty frame list"), ("5-1", "the end must not precede the start"),
    ("1-4x0", "the step must be 1 or more, not 0"), ("1-4x-2", "the step must be 1 or more, not -2"),
    ("a-b", "bad frame range 'a-b'"), ("1..4", "bad frame range '1..4'"),
])
def test_bad_frame_lists_are_usage_errors(bad, message):
    with pytest.raises(FrameSpecError, match=message):
        select_frames(bad, 1, 12)


@pytest.mark.parametrize("spec, message", [
    ("1-1000000000", "frames 13-1000000000 lie outside the shot's range 1-12"),
    ("0-5", "frame 0 lies outside the shot's range 1-12"),
    ("1-100x2", "frames 13-99x2 lie outside"),            # the stepped frames, not the bounds asked
    ("-3-0,5,13-14x3", "frames -3-0, 13 lie outside"),   # 13-14x3 holds only 13
])
def test_frames_outside_the_shot_are_refused_as_ranges(spec, message):
    with pytest.raises(FrameSpecError) as err:
        select_frames(spec, 1, 12)
    assert message in str(err.value)


def test_frame_numbered_paths():
    assert frame_path("render/ball.####.exr", 7) == "render/ball.0007.exr"
    assert frame_path("art/#.png", 12) == "art/0012.png"          # one # is four digits (oiiotool, Nuke)
    assert frame_path("art/##.png", 7) == "art/07.png"            # a run of #: that many digits
    assert frame_path("art/######.png", 7) == "art/000007.png"
    assert frame_path("art/@.png", 7) == "art/7.png"              # @: one digit each
    assert frame_path("art/@@@.png", 7) == "art/007.png"
    assert frame_path("art/####.png", 12345) == "art/12345.png"  # padding, never truncation
    assert frame_path("art/%04d.png", 12) == "art/0012.png"
    assert frame_path("art/%d.png", 12) == "art/12.png"
    assert frame_path("plate.png", 3) == "plate.png"
