"""Colour: the pinned OCIO config against the sRGB and ACEScg definitions."""

from pathlib import Path

import numpy as np
import pytest

from celtex.nodes.colour import (
    CONFIG_NAME, DEFAULT_DISPLAY, DEFAULT_VIEW, ColourError, config, config_identity, to_display, to_scene_linear,
    views,
)


def _srgb_decode(v: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB EOTF, written out independently of OCIO."""
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


# Linear Rec.709 (D65) to ACEScg (AP1, D60), Bradford-adapted, as published with ACES.
REC709_TO_AP1 = np.array([
    [0.6130974, 0.3395231, 0.0473794],
    [0.0701937, 0.9163539, 0.0134524],
    [0.0206156, 0.1095698, 0.8698146],
])


def test_config_is_pinned_and_scene_linear_is_acescg() -> None:
    assert "latest" not in CONFIG_NAME
    assert config().getRoleColorSpace("scene_linear") == "ACEScg"


def test_srgb_to_acescg_matches_the_definitions() -> None:
    rng = np.random.default_rng(3)
    srgb = rng.random((50, 3)).astype(np.float32)
    expected = _srgb_decode(srgb.astype(np.float64)) @ REC709_TO_AP1.T
    got = to_scene_linear(srgb, "sRGB Encoded Rec.709 (sRGB)")
    np.testing.assert_allclose(got, expected, rtol=0, atol=5e-5)  # measured 1.34e-5
    grey = to_scene_linear(np.full((1, 1, 3), 0.5, np.float32), "srgb_tx")  # an alias
    np.testing.assert_allclose(grey, 0.2140411, rtol=0, atol=2e-5)  # neutral stays neutral; measured 4.2e-6
    assert np.ptp(grey) < 1e-6  # measured 1.5e-8


def test_openimageio_colourspace_names_resolve() -> None:
    one = np.ones((2, 3), np.float32)
    np.testing.assert_allclose(to_scene_linear(one * 0.5, "srgb_rec709_scene"), to_scene_linear(one * 0.5, "srgb_tx"))
    np.testing.assert_allclose(to_scene_linear(one * 0.3, "lin_ap1_scene"), one * 0.3, rtol=0, atol=1e-7)  # measured 0


def test_painted_srgb_comes_back_as_painted_through_the_default_view() -> None:
    levels = np.arange(0, 256, 5, dtype=np.float64) / 255.0
    r, g, b = np.meshgrid(levels, levels, levels, indexing="ij")
    srgb = np.stack([r, g, b], axis=-1).reshape(-1, 3).astype(np.float32)
    back = to_display(to_scene_linear(srgb, "sRGB Encoded Rec.709 (sRGB)"))
    assert np.abs(back - srgb).max() < 0.02 / 255.0  # measured 0.0044 / 255
    assert (DEFAULT_DISPLAY, DEFAULT_VIEW) == ("sRGB - Display", "Un-tone-mapped")


def test_aces_tone_mapped_view_is_available_and_does_not_give_paint_back() -> None:
    assert "ACES 1.0 - SDR Video" in views()
    mid = to_scene_linear(np.full((1, 3), 0.5, np.float32), "srgb_tx")
    toned = to_display(mid, view="ACES 1.0 - SDR Video")
    assert abs(float(toned[0, 0]) - 0.5) > 5.0 / 255.0


def test_alpha_passes_through_unchanged() -> None:
    rgba = np.random.default_rng(4).random((4, 5, 4)).astype(np.float32)
    assert np.array_equal(to_scene_linear(rgba, "srgb_tx")[..., 3], rgba[..., 3])
    assert np.array_equal(to_display(rgba)[..., 3], rgba[..., 3])
    assert to_display(rgba).shape == (4, 5, 4)


def test_unknown_names_list_what_exists() -> None:
    with pytest.raises(ColourError, match="unknown colour space 'sRGBB'.*ACEScg"):
        to_scene_linear(np.zeros((1, 3)), "sRGBB")
    with pytest.raises(ColourError, match="unknown display 'sRGB'.*sRGB - Display"):
        to_display(np.zeros((1, 3)), display="sRGB")
    with pytest.raises(ColourError, match="unknown view 'Filmic'.*Un-tone-mapped"):
        to_display(np.zeros((1, 3)), view="Filmic")
    with pytest.raises(ColourError, match="shape"):
        to_display(np.zeros((4, 2)))


def _studio_config_with_a_lut(folder, gain: float):
    """A config file: the pinned one plus ``lut_space``, a 1-D LUT scaling by ``gain`` into the
    reference (ACES2065-1), the LUT in ``luts/`` beside it."""
    import PyOpenColorIO as ocio

    cfg = ocio.Config.CreateFromFile(f"ocio://{CONFIG_NAME}")
    cfg.setSearchPath("luts")
    space = ocio.ColorSpace(name="lut_space")
    space.setTransform(ocio.FileTransform(src="gain.spi1d"), ocio.COLORSPACE_DIR_TO_REFERENCE)
    cfg.addColorSpace(space)
    (folder / "luts").mkdir(exist_ok=True)
    (folder / "luts" / "gain.spi1d").write_text(f"Version 1\nFrom 0.0 1.0\nLength 2\nComponents 1\n{{\n0.0\n{gain}\n}}\n")
    (folder / "config.ocio").write_text(cfg.serialize())
    return folder / "config.ocio"


def test_ocio_environment_variable_names_the_config_used(tmp_path, monkeypatch) -> None:
    pinned = config_identity()
    with pytest.raises(ColourError, match="unknown colour space 'lut_space'"):
        to_scene_linear(np.zeros((1, 3)), "lut_space")
    monkeypatch.setenv("OCIO", str(_studio_config_with_a_lut(tmp_path, 2.0)))
    grey = to_scene_linear(np.full((1, 3), 0.25, np.float32), "lut_space")
    np.testing.assert_allclose(grey, 0.5, atol=1e-4)  # LUT x2, then AP0 -> AP1 keeps a neutral: measured 0.5
    studio = config_identity()
    assert studio != pinned
    monkeypatch.setenv("OCIO", str(tmp_path / "missing.ocio"))
    with pytest.raises(ColourError, match=r"cannot load the OCIO config \$OCIO=.*missing.ocio"):
        to_scene_linear(np.zeros((1, 3)), "ACEScg")
    assert config_identity() not in (pinned, studio)  # planning goes on; the colour nodes fail saying why
    monkeypatch.delenv("OCIO")
    assert config_identity() == pinned and config().getColorSpace("lut_space") is None  # back to the built-in


def test_config_identity_follows_the_luts_content_not_the_configs_place(tmp_path, monkeypatch) -> None:
    identities = {}
    for name, gain in (("a", 2.0), ("b", 2.0), ("c", 3.0)):
        (tmp_path / name).mkdir()
        monkeypatch.setenv("OCIO", str(_studio_config_with_a_lut(tmp_path / name, gain)))
        identities[name] = config_identity()
    assert identities["a"] == identities["b"]  # another folder, same files: same keys on every machine
    assert identities["c"] != identities["a"]  # the LUT says something else


def test_ocio_changes_the_keys_of_the_nodes_that_convert_colour_and_only_theirs(tmp_path, monkeypatch) -> None:
    from celtex.graph.cache import Cache
    from celtex.graph.evaluate import make_plan
    from celtex.graph.shot import load_shot

    shot = load_shot(Path(__file__).resolve().parent.parent / "sample_shots" / "ball" / "shot.usda")
    cache = Cache(tmp_path / "cache")
    before = make_plan(shot, [1], cache).keys[1]
    monkeypatch.setenv("OCIO", "ocio://cg-config-v2.2.0_aces-v1.3_ocio-v2.4")  # another built-in
    after = make_plan(shot, [1], cache).keys[1]
    changed = {path.rsplit("/", 1)[-1] for path in before if before[path] != after[path]}
    # the colour converters, and what is downstream of them
    assert changed == {"Scan", "Trace", "FitDrawing", "Warp", "Render", "Composite", "Preview", "ContactRow"}
