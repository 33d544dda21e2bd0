"""Image I/O: windows, channels, round trips and every way a file can be bad."""

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from celtex.nodes.imageio import ImageReadError, ImageWriteError, read_image, write_exr, write_png8


def _ramp(height: int, width: int, nchannels: int) -> np.ndarray:
    """Distinct values per row, column and channel, so a transpose or shuffle shows."""
    y, x, c = np.meshgrid(np.arange(height), np.arange(width), np.arange(nchannels), indexing="ij")
    return (y * 1000.0 + x + c * 0.25).astype(np.float32)


@pytest.mark.parametrize("nchannels", [1, 3, 4])
def test_exr_round_trip_is_exact_and_not_transposed(tmp_path: Path, nchannels: int) -> None:
    pixels = _ramp(5, 7, nchannels)
    names = ["Y"] if nchannels == 1 else list("RGBA"[:nchannels])
    path = tmp_path / "ramp.exr"
    write_exr(path, pixels, names, attributes={"oiio:ColorSpace": "ACEScg", "celtex:node": "Scan"})
    image = read_image(path)
    assert image.pixels.shape == (5, 7, nchannels)
    assert image.pixels.dtype == np.float32
    np.testing.assert_array_equal(image.pixels, pixels)
    assert image.channels == tuple(names)
    # OpenImageIO 3 reports its interop id for ACEScg; the OCIO config knows both names.
    assert image.colourspace in {"ACEScg", "lin_ap1_scene"}
    assert image.attributes["celtex:node"] == "Scan"
    assert not image.straight_alpha


def test_half_exr_rounds_to_half_precision(tmp_path: Path) -> None:
    pixels = np.random.default_rng(1).uniform(0, 4, (4, 6, 2)).astype(np.float32)
    write_exr(tmp_path / "h.exr", pixels, ["u", "v"], pixel_type="half", compression="piz")
    back = read_image(tmp_path / "h.exr").pixels
    np.testing.assert_array_equal(back, pixels.astype(np.float16).astype(np.float32))


def test_display_window_is_returned_with_zeros_outside_the_data_window(tmp_path: Path) -> None:
    # An EXR whose data window (2,1)-(5,3) lies inside a 8x6 display window at origin (0,0),
    # and overhangs a second file's display window: written with OIIO directly.
    data = _ramp(3, 4, 3) + 1.0
    spec = oiio.ImageSpec(4, 3, 3, "float")
    spec.x, spec.y = 2, 1
    spec.full_x, spec.full_y, spec.full_width, spec.full_height = 0, 0, 8, 6
    out = oiio.ImageOutput.create(str(tmp_path / "w.exr"))
    assert out.open(str(tmp_path / "w.exr"), spec)
    assert out.write_image(data)
    out.close()
    image = read_image(tmp_path / "w.exr")
    assert image.pixels.shape == (6, 8, 3)
    assert image.data_window == (2, 1, 4, 3) and image.display_window == (0, 0, 8, 6)
    np.testing.assert_array_equal(image.pixels[1:4, 2:6], data)
    mask = np.ones((6, 8), bool)
    mask[1:4, 2:6] = False
    assert np.all(image.pixels[mask] == 0)


def test_data_window_overhanging_the_display_window_is_cropped(tmp_path: Path) -> None:
    data = _ramp(4, 4, 1) + 1.0
    spec = oiio.ImageSpec(4, 4, 1, "float")
    spec.x, spec.y = -2, 1
    spec.full_x, spec.full_y, spec.full_width, spec.full_height = 0, 0, 3, 3
    out = oiio.ImageOutput.create(str(tmp_path / "o.exr"))
    assert out.open(str(tmp_path / "o.exr"), spec)
    assert out.write_image(data)
    out.close()
    pixels = read_image(tmp_path / "o.exr").pixels
    assert pixels.shape == (3, 3, 1)
    assert np.all(pixels[0] == 0)  # display row 0 is above the data window
    np.testing.assert_array_equal(pixels[1:3, 0:2], data[0:2, 2:4])  # data x=0,1 -> columns 2,3
    assert np.all(pixels[:, 2] == 0)  # display column 2 = data x=2, beyond the data's right edge


def test_valid_openexr_images(testdata: Path) -> None:
    t01 = read_image(testdata / "exr/valid/t01.exr")
    assert t01.pixels.shape == (300, 400, 3) and t01.channels == ("R", "G", "B")
    assert np.isfinite(t01.pixels).all() and t01.pixels.max() > 0
    ramps = read_image(testdata / "exr/valid/GrayRampsHorizontal.exr")
    assert ramps.pixels.shape == (800, 800, 1) and ramps.channels == ("Y",)
    y = ramps.channel("Y")
    assert y.shape == (800, 800) and np.ptp(y) > 0.5
    with pytest.raises(ValueError, match=r"no channel 'R'; the image has \['Y'\]"):
        ramps.channel("R")
    rings = read_image(testdata / "exr/valid/BrightRingsNanInf.exr")
    assert rings.pixels.shape == (800, 800, 3)
    assert np.isnan(rings.pixels).any() and np.isinf(rings.pixels).any()
    with pytest.raises(ImageReadError, match="NaN or infinite"):
        read_image(testdata / "exr/valid/BrightRingsNanInf.exr", reject_nonfinite=True)
    read_image(testdata / "exr/valid/t01.exr", reject_nonfinite=True)


def test_every_damaged_openexr_image_is_refused(testdata: Path) -> None:
    damaged = sorted((testdata / "exr/damaged").glob("*.exr"))
    assert len(damaged) == 7
    for path in damaged:
        with pytest.raises(ImageReadError) as info:
            read_image(path)
        assert str(path) in str(info.value)
        assert info.value.message  # OIIO's reason, never empty


def test_truncated_exr_is_refused(tmp_path: Path) -> None:
    write_exr(tmp_path / "full.exr", np.random.default_rng(0).random((64, 64, 4), dtype=np.float32), "RGBA")
    data = (tmp_path / "full.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(ImageReadError, match="cut.exr"):
        read_image(tmp_path / "cut.exr")
    (tmp_path / "head.exr").write_bytes(data[:40])
    with pytest.raises(ImageReadError, match="head.exr"):
        read_image(tmp_path / "head.exr")


def test_missing_and_non_image_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ImageReadError, match="no such file"):
        read_image(tmp_path / "absent.exr")
    (tmp_path / "notes.exr").write_text("not an image")
    with pytest.raises(ImageReadError, match="notes.exr"):
        read_image(tmp_path / "notes.exr")
    with pytest.raises(ImageReadError, match="not a regular file"):
        read_image(tmp_path)


def test_png8_round_trip_keeps_straight_alpha(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    levels = rng.integers(0, 256, (9, 11, 4))
    levels[0, 0, 3] = 0  # a transparent pixel keeps its colour: alpha is straight
    write_png8(tmp_path / "p.png", levels / 255.0)
    image = read_image(tmp_path / "p.png")
    assert image.straight_alpha and image.channels == ("R", "G", "B", "A")
    np.testing.assert_array_equal(np.round(image.pixels * 255), levels)
    write_png8(tmp_path / "g.png", np.full((3, 2, 1), 2.0))  # clipped
    assert np.all(read_image(tmp_path / "g.png").pixels == 1.0)


def test_bad_writes_say_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ImageWriteError, match=r"\(height, width, channels\)"):
        write_exr(tmp_path / "a.exr", np.zeros((4, 4)), ["Y"])
    with pytest.raises(ImageWriteError, match="3 channel names"):
        write_exr(tmp_path / "a.exr", np.zeros((4, 4, 4)), "RGB")
    with pytest.raises(ImageWriteError, match="pixel_type"):
        write_exr(tmp_path / "a.exr", np.zeros((4, 4, 1)), ["Y"], pixel_type="double")
    with pytest.raises(ImageWriteError, match="1 to 4"):
        write_png8(tmp_path / "a.png", np.zeros((4, 4, 5)))
    with pytest.raises(ImageWriteError, match="header attribute 'bad'"):
        write_exr(tmp_path / "a.exr", np.zeros((4, 4, 1)), ["Y"], attributes={"bad": object()})
    with pytest.raises(ImageWriteError, match="nowhere"):
        write_exr(tmp_path / "nowhere" / "a.exr", np.zeros((4, 4, 1)), ["Y"])


def test_exr_carries_no_time_stamp_so_same_pixels_give_same_bytes(tmp_path: Path) -> None:
    pixels = np.arange(48, dtype=np.float32).reshape(4, 4, 3)
    write_exr(tmp_path / "a.exr", pixels, ("R", "G", "B"))
    assert "DateTime" not in read_image(tmp_path / "a.exr").attributes
    write_exr(tmp_path / "b.exr", pixels, ("R", "G", "B"))
    assert (tmp_path / "a.exr").read_bytes() == (tmp_path / "b.exr").read_bytes()
