"""Where ``celtex render`` puts things: the cache (``--cache`` over ``$CELTEX_CACHE`` over the
shot's ``cacheDir`` over ``.celtex/cache`` beside the shot) and the terminal outputs
(beside the shot, or under ``--out``). Run on the toy shot of tests/toy_shot.py."""

import json
from pathlib import Path

import pytest
from toy_shot import write_toy_shot

from celtex.graph.cache import MANIFEST, Cache
from celtex.graph.cli import main

ENTRIES = 1 + 1 + 4 + 4  # Source and Scale once, Source2 and Sum per frame


def committed(root: Path) -> int:
    """How many committed entries a cache folder holds, each verified (0 when there is none)."""
    if not root.exists():
        return 0
    cache = Cache(root)
    entries = list(cache.entries())
    assert all(cache.lookup(t, k) is not None for t, k, _ in entries)
    return len(entries)


def values(render_dir: Path) -> list[float]:
    return [json.loads((render_dir / f"toy.{f:04d}.json").read_text())["value"] for f in range(1, 5)]


@pytest.fixture
def shot(tmp_path, monkeypatch) -> Path:
    monkeypatch.delenv("CELTEX_CACHE", raising=False)
    return write_toy_shot(tmp_path / "shot", frames=4)


def author_cache_dir(shot: Path, relative: str) -> None:
    text = shot.read_text()
    shot.write_text(text.replace("uniform int2 resolution = (64, 48)",
                                 f"uniform int2 resolution = (64, 48)\n    uniform asset cacheDir = @{relative}@"))


EXPECTED = [3 * 2 + 10 * f + f for f in range(1, 5)]


def test_by_default_the_cache_and_outputs_lie_beside_the_shot(shot):
    assert main(["render", str(shot), "--quiet"]) == 0
    assert committed(shot.parent / ".celtex" / "cache") == ENTRIES
    assert values(shot.parent / "render") == EXPECTED


def test_the_shot_s_cache_dir_is_relative_to_the_shot_layer(shot, tmp_path, monkeypatch):
    author_cache_dir(shot, "../team-cache")
    monkeypatch.chdir(tmp_path / "shot" / "data")  # not where the shot is: the layer decides
    assert main(["render", str(shot), "--quiet"]) == 0
    assert committed(tmp_path / "team-cache") == ENTRIES
    assert not (shot.parent / ".celtex" / "cache").exists()


def test_celtex_cache_overrides_the_shot_s_cache_dir(shot, tmp_path, monkeypatch):
    author_cache_dir(shot, "../team-cache")
    monkeypatch.setenv("CELTEX_CACHE", str(tmp_path / "env-cache"))
    assert main(["render", str(shot), "--quiet"]) == 0
    assert committed(tmp_path / "env-cache") == ENTRIES
    assert committed(tmp_path / "team-cache") == 0 and not (shot.parent / ".celtex" / "cache").exists()


def test_the_cache_option_overrides_celtex_cache_and_cache_dir(shot, tmp_path, monkeypatch, capsys):
    author_cache_dir(shot, "../team-cache")
    monkeypatch.setenv("CELTEX_CACHE", str(tmp_path / "env-cache"))
    assert main(["render", str(shot), "--quiet", "--cache", str(tmp_path / "cli-cache")]) == 0
    assert f"cache {tmp_path / 'cli-cache'}" in capsys.readouterr().out
    assert committed(tmp_path / "cli-cache") == ENTRIES
    assert committed(tmp_path / "env-cache") == committed(tmp_path / "team-cache") == 0
    # and a second render into the same cache finds everything there
    assert main(["render", str(shot), "--quiet", "--cache", str(tmp_path / "cli-cache")]) == 0
    assert "computed" not in capsys.readouterr().out
    # the cache command reads $CELTEX_CACHE too: it looks there, and says that no cache is there yet
    assert main(["cache", "info"]) == 2
    assert str(tmp_path / "env-cache") in capsys.readouterr().err
    assert not (tmp_path / "env-cache").exists()  # and makes none


def test_out_puts_the_terminal_outputs_under_another_folder(shot, tmp_path):
    out = tmp_path / "elsewhere"
    assert main(["render", str(shot), "--quiet", "--out", str(out)]) == 0
    assert values(out / "render") == EXPECTED  # the shot's relative output paths, under --out
    assert not (shot.parent / "render").exists()
    assert committed(shot.parent / ".celtex" / "cache") == ENTRIES  # --out moves outputs, not the cache
    assert not list(out.rglob(f"*{MANIFEST}"))
