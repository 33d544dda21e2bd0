"""Frame lists and frame-numbered paths."""

import pytest

from celtex.graph.frames import FrameSpecError, frame_path, parse_frames


def test_frame_lists():
    assert parse_frames("1-5,30-40x2") == [1, 2, 3, 4, 5, 30, 32, 34, 36, 38, 40]
    assert parse_frames("7") == [7]
    assert parse_frames("3-3, 1-2") == [1, 2, 3]


@pytest.mark.parametrize("bad", ["", "5-1", "1-4x0", "a-b", "1..4"])
def test_bad_frame_lists_are_usage_errors(bad):
    with pytest.raises(FrameSpecError):
        parse_frames(bad)


def test_frame_numbered_paths():
    assert frame_path("render/ball.####.exr", 7) == "render/ball.0007.exr"
    assert frame_path("art/%04d.png", 12) == "art/0012.png"
    assert frame_path("art/#.png", 123) == "art/123.png"
    assert frame_path("plate.png", 3) == "plate.png"
