"""Outputs: they stay under the output root and off the shot's inputs, they are files of
their own (copies, never links into the cache), and nothing hidden is left behind.

Containment is refused before anything runs: exit 2, naming prim, attribute and path, and
no cache folder made. Most tests use the toy shot of tests/toy_shot.py; the ball shows the
overwrite of the drawings and the texture that the issue reported.
"""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sample_shots import copy_sample_shot
from test_engine import CELTEX, verify_cache
from toy_shot import write_toy_shot

from celtex.graph.cache import MANIFEST, TMP_PREFIX
from celtex.graph.cli import main
from celtex.graph.containment import can_coincide


def set_output(shot: Path, path: str, *, extra: str = "") -> None:
    """Point the toy shot's output /Shot/Result at ``path`` (and add ``extra`` prim text)."""
    text = shot.read_text().replace('"render/toy.####.json"', f'"{path}"')
    shot.write_text(text.replace("    def CeltexOutput \"Result\"", extra + "    def CeltexOutput \"Result\"", 1))


def render(shot: Path, capsys, *extra) -> tuple[int, str]:
    capsys.readouterr()
    code = main(["render", str(shot), "--quiet", *extra])
    return code, capsys.readouterr().err


def everything(folder: Path) -> set[Path]:
    return {p.relative_to(folder) for p in folder.rglob("*")}


def digest_tree(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def hidden(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*")]


# -- containment ------------------------------------------------------------------------------

@pytest.mark.parametrize("path, out, why", [
    ("../../../escaped.####.json", None, "leaves the output root"),
    ("../escaped/toy.####.json", "a/b/c/d", "leaves the output root"),
    ("ABS/shows/x/evil.####.json", None, "is an absolute path"),
    ("ABS/shows/x/evil.####.json", "a/b/c/d", "is an absolute path"),
])
def test_an_output_outside_the_output_root_is_refused_before_anything_runs(tmp_path, capsys, monkeypatch,
                                                                           path, out, why):
    shot = write_toy_shot(tmp_path / "shows" / "seq" / "shot", frames=2)
    path = path.replace("ABS", str(tmp_path))  # absolute, but inside the test's own folder
    set_output(shot, path)
    monkeypatch.chdir(tmp_path)
    before = everything(tmp_path)
    code, err = render(shot, capsys, *(["--out", out] if out else []))
    assert code == 2
    assert f"/Shot/Result.path @{path}@ {why}" in err, err
    assert everything(tmp_path) == before  # nothing computed, no cache made, nothing written


def test_a_preview_on_the_drawings_and_a_sheet_on_the_texture_are_refused(tmp_path, capsys):
    ball = copy_sample_shot("ball", tmp_path)
    text = ball.read_text()
    text = text.replace('"render/ball.####.png"', '"art/####.png"').replace('"render/ball_contact_sheet.png"', '"texture.png"')
    ball.write_text(text)
    inputs = digest_tree(ball.parent)
    code, err = render(ball, capsys)
    assert code == 2
    # the drawings are one asset path per frame: each is named
    assert f"/Shot/Preview.path @art/####.png@ would overwrite an input of the shot, /Graph/Scan.inputs:art ({ball.parent}/art/0001.png)" in err, err
    assert f"({ball.parent}/art/0012.png)" in err
    assert "/Shot/ContactSheet.path @texture.png@ would overwrite an input of the shot, /Graph/Render.inputs:texture" in err
    assert digest_tree(ball.parent) == inputs and not (ball.parent / ".celtex").exists()


@pytest.mark.parametrize("path, out, what", [
    ("data/in.txt", None, "/Graph/Source.inputs:file"),        # a file a node reads
    ("graph.usda", None, "a layer of its stack"),
    ("data", None, "the folder of an input"),                  # a folder holding an input
    ("shot/data/in.#.txt", "..", None),                        # a pattern that cannot name in.txt
    ("shot/graph.usda", "..", "a layer of its stack"),        # through --out
    (".celtex/cache/toy_sum/x.####.json", None, "the cache folder"),
])
def test_an_output_onto_an_input_the_cache_or_a_layer_is_refused(tmp_path, capsys, monkeypatch, path, out, what):
    shot = write_toy_shot(tmp_path / "shot", frames=2)
    set_output(shot, path)
    monkeypatch.chdir(shot.parent)
    code, err = render(shot, capsys, *(["--out", out] if out else []))
    if what is None:  # beside an input, never on it: allowed, and written
        assert code == 0, err
        assert (shot.parent / "data/in.0001.txt").is_file()  # a single # is four digits
        return
    assert code == 2 and f"/Shot/Result.path @{path}@ would " in err and what in err, err
    assert not (shot.parent / ".celtex").exists()


def test_two_outputs_naming_one_file_are_refused(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=2)
    set_output(shot, "render/toy.####.json", extra='    def CeltexOutput "Frames"\n    {\n'
               '        uniform string path = "render/toy.%04d.json"\n        rel source = </Graph/Sum.outputs:frame>\n    }\n')
    code, err = render(shot, capsys)
    assert code == 2 and "/Shot/Result.path @render/toy.####.json@ would overwrite the output /Shot/Frames.path" in err, err


@pytest.mark.parametrize("cache, held", [(".", "a layer of its stack"), ("data", "/Graph/Source.inputs:file"),
                                         ("data/cache", None), ("../elsewhere", None)])
def test_the_cache_may_be_anywhere_that_holds_no_input(tmp_path, capsys, monkeypatch, cache, held):
    monkeypatch.delenv("CELTEX_CACHE", raising=False)
    shot = write_toy_shot(tmp_path / "shot", frames=2)
    code, err = render(shot, capsys, "--cache", str(shot.parent / cache))
    if held is None:
        assert code == 0, err
        assert verify_cache(shot.parent / cache) == 1 + 1 + 2 + 2
    else:
        assert code == 2 and "holds inputs of the shot: " in err and "(from --cache)" in err, err
        assert held in err and "choose a folder with no input inside" in err


def test_frame_patterns_coincide_where_some_frame_of_each_names_one_file():
    assert can_coincide("/s/art/####.png", "/s/art/%04d.png")
    assert can_coincide("/s/art/####.png", "/s/art/0003.png")
    assert can_coincide("/s/r/a.####.png", "/s/r/a.#.png")  # frame 1234 of one, frame 1234 of the other
    assert not can_coincide("/s/r/a.####.png", "/s/r/a.v2.png")
    assert not can_coincide("/s/r/a.####.png", "/s/r/b.####.png")
    assert not can_coincide("/s/r/a.####.png", "/s/r/a.0001.exr") and can_coincide("/s/r/a.%04d.png", "/s/r/a.12.png")
    assert can_coincide("/s/r/####/a.png", "/s/r/-3/a.png") and not can_coincide("/s/r/####/a.png", "/s/r/x3/a.png")
    assert can_coincide("/s/r/", "/s/r/x/####.png", below=True)
    assert not can_coincide("/s/r/", "/s/rx/####.png", below=True)
    assert can_coincide("/s/####/", "/s/0001/a.png", below=True)


# -- deliverables -----------------------------------------------------------------------------

def cache_files(root: Path) -> list[Path]:
    return [p for folder in root.iterdir() if folder.is_dir() and not folder.name.startswith(".")
            for p in folder.iterdir()]


def test_deliverables_are_files_of_their_own_and_entries_are_read_only(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=3)
    assert render(shot, capsys)[0] == 0
    entries = cache_files(shot.parent / ".celtex/cache")
    assert len(entries) == 8 + (1 + 3) + 1 + 2 * 3  # 8 manifests, the sources', scale's and sums' files
    assert {oct(p.stat().st_mode & 0o777) for p in entries} == {"0o444"}
    inodes = {p.stat().st_ino for p in entries}
    for f in (1, 2, 3):
        out = (shot.parent / f"render/toy.{f:04d}.json").stat()
        assert out.st_nlink == 1 and out.st_ino not in inodes
        assert out.st_mode & 0o200  # the user's to edit


def test_an_output_edited_in_place_leaves_its_entry_alone_and_the_next_render_restores_it(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=2)
    assert render(shot, capsys)[0] == 0
    cache_root = shot.parent / ".celtex/cache"
    before = digest_tree(cache_root / "toy_sum")
    out = shot.parent / "render/toy.0001.json"
    original = out.read_bytes()
    with open(out, "r+b") as f:  # edited in place, as an editor saving over the file would
        f.write(b"{}      ")
    assert digest_tree(cache_root / "toy_sum") == before and verify_cache(cache_root) == 6
    assert render(shot, capsys)[0] == 0
    assert out.read_bytes() == original and not hidden(shot.parent / "render")


def test_three_re_renders_of_the_ball_leave_no_hidden_file_and_touch_no_unchanged_output(tmp_path, capsys):
    ball = copy_sample_shot("ball", tmp_path)
    assert render(ball, capsys, "--frames", "1-2")[0] == 0
    outputs = sorted(p for p in (ball.parent / "render").rglob("*") if p.is_file())
    assert len(outputs) == 2 * 2 + 1  # frame and preview per frame, and the sheet
    first = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in outputs if p.name != "ball_contact_sheet.png"}
    for _ in range(3):
        assert render(ball, capsys, "--frames", "1-2")[0] == 0
        assert hidden(ball.parent / "render") == []
        assert not list((ball.parent / ".celtex/cache").rglob(f"{TMP_PREFIX}*"))
    assert {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in first} == first
    assert all(p.stat().st_nlink == 1 for p in outputs)


def test_an_output_left_as_a_link_to_its_entry_by_an_older_celtex_becomes_a_copy(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=1)
    assert render(shot, capsys)[0] == 0
    out = shot.parent / "render/toy.0001.json"
    entry = next(p for p in (shot.parent / ".celtex/cache/toy_sum").glob("*.data.json"))
    out.unlink()
    os.link(entry, out)
    assert render(shot, capsys)[0] == 0
    assert out.stat().st_nlink == 1 and entry.stat().st_nlink == 1
    assert out.read_bytes() == entry.read_bytes() and not hidden(out.parent)


def test_an_output_that_cannot_be_written_fails_alone_and_leaves_no_temporary(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=3)
    (shot.parent / "render/toy.0002.json").mkdir(parents=True)  # a folder where frame 2 goes
    code, err = render(shot, capsys)
    assert code == 1
    assert f"cannot write the output /Shot/Result of frame 2 to {shot.parent}/render/toy.0002.json" in err, err
    assert sorted(p.name for p in (shot.parent / "render").iterdir()) == ["toy.0001.json", "toy.0002.json", "toy.0003.json"]
    assert not hidden(shot.parent / "render")


# -- cache gc: debris is what no live writer holds ----------------------------------------------

WRITER = """
import sys, time
from pathlib import Path
from celtex.graph.cache import Cache
from celtex.graph.writers import temporary_beside
cache = Cache(Path(sys.argv[1]))
cache.temp_path("toy_sum", "k" * 32, "data", ".json").write_text("half")
temporary_beside(Path(sys.argv[2]) / "toy.0001.json", cache.writer).write_text("half")
print("ready", flush=True)
time.sleep(600)
"""


def test_gc_removes_a_killed_writers_debris_and_keeps_a_live_writers(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=1)
    assert render(shot, capsys)[0] == 0
    cache_root, outputs = shot.parent / ".celtex/cache", shot.parent / "render"
    writers = [subprocess.Popen([sys.executable, "-c", WRITER, str(cache_root), str(outputs)],
                                stdout=subprocess.PIPE, text=True) for _ in range(2)]
    try:
        for w in writers:
            assert w.stdout.readline() == "ready\n"
        temporaries = lambda: (sorted(cache_root.rglob(f"{TMP_PREFIX}*")), hidden(outputs))  # noqa: E731
        assert [len(t) for t in temporaries()] == [2, 2]
        writers[0].send_signal(signal.SIGKILL)
        writers[0].wait()
        assert main(["cache", "gc", "--cache", str(cache_root)]) == 0
        in_cache, beside = temporaries()
        assert len(in_cache) == 1 and len(beside) == 1  # the live writer's, however young
        assert capsys.readouterr().out.endswith("removed 2 temporary, 0 orphans, 0 quarantined, 0 entries\n")
    finally:
        for w in writers:
            w.kill()
            w.wait()
    assert main(["cache", "gc", "--cache", str(cache_root)]) == 0
    assert temporaries() == ([], [])
    assert verify_cache(cache_root) == 4 and json.loads((outputs / "toy.0001.json").read_text())["value"] == 6 + 10 + 1


def test_gc_run_again_and_again_during_a_render_takes_nothing_the_render_needs(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=4, sleep=0.3)
    cache_root = shot.parent / ".celtex/cache"
    proc = subprocess.Popen([*CELTEX, "render", str(shot), "--quiet", "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sweeps = 0
    while proc.poll() is None and sweeps < 2000:  # bounded: the render takes a few seconds
        sweeps += main(["cache", "gc", "--cache", str(cache_root)]) == 0
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    print("gc sweeps during the render:", sweeps)
    assert sweeps > 5  # measured 519-823: gc ran all through the render
    assert verify_cache(cache_root) == 1 + 1 + 4 + 4
    for f in range(1, 5):
        assert json.loads((shot.parent / f"render/toy.{f:04d}.json").read_text())["value"] == 6 + 10 * f + f


def test_gc_removes_entry_files_without_a_manifest_whatever_their_age(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=2)
    assert render(shot, capsys)[0] == 0
    cache_root = shot.parent / ".celtex/cache"
    manifest = next((cache_root / "toy_sum").glob(f"*{MANIFEST}"))
    manifest.unlink()  # as a commit cut short between its files and its manifest
    assert main(["cache", "gc", "--cache", str(cache_root)]) == 0
    assert "0 temporary, 2 orphans" in capsys.readouterr().out
    assert verify_cache(cache_root) == 5 and len(cache_files(cache_root)) == 5 + (1 + 2) + 1 + 2


def test_gc_of_a_shot_removes_the_hidden_links_an_older_celtex_left_beside_its_outputs(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=2)
    assert render(shot, capsys)[0] == 0
    render_dir = shot.parent / "render"
    old = [render_dir / ".toy.0001.json.8bb76407", render_dir / ".toy.0002.json.d913325e"]
    kept = [render_dir / ".toy.0001.json.notahex", render_dir / ".other.json.8bb76407", render_dir / "notes.txt"]
    for path in old + kept:
        path.write_text("x")
    assert main(["cache", "gc", str(shot)]) == 0
    assert "removed 2 hidden links an older celtex left beside the outputs" in capsys.readouterr().out
    assert not any(p.exists() for p in old) and all(p.exists() for p in kept)


def test_cache_commands_without_a_shot_or_cache_say_none_exists_and_make_none(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("CELTEX_CACHE", raising=False)
    for action in ("info", "gc"):
        assert main(["cache", action]) == 2
        err = capsys.readouterr().err
        assert f"no cache at {tmp_path}/.celtex/cache (the default: .celtex/cache in the current folder)" in err
    assert list(tmp_path.iterdir()) == []
    shot = write_toy_shot(tmp_path / "shot", frames=2)
    assert render(shot, capsys)[0] == 0
    assert main(["cache", "info", str(shot)]) == 0
    out = capsys.readouterr().out
    assert f"cache {shot.parent}/.celtex/cache" in out and "toy_sum" in out


def test_a_killed_render_leaves_debris_that_gc_removes(tmp_path):
    shot = write_toy_shot(tmp_path / "shot", frames=2, sleep=30.0)
    proc = subprocess.Popen([*CELTEX, "render", str(shot), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    sum_dir = shot.parent / ".celtex/cache/toy_sum"
    for _ in range(1200):  # a minute at most, until it is half-way through writing
        if sum_dir.exists() and any(p.name.startswith(TMP_PREFIX) for p in sum_dir.iterdir()):
            break
        assert proc.poll() is None
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    gc = subprocess.run([*CELTEX, "cache", "gc", str(shot)], capture_output=True, text=True)
    assert gc.returncode == 0 and "removed 1 temporary" in gc.stdout, gc.stdout + gc.stderr  # frame 1's half sum
    assert not list(sum_dir.glob(f"{TMP_PREFIX}*")) and not list((sum_dir.parent / ".locks").glob("*.lock"))


@pytest.mark.parametrize("refused", [[], ["reflink"], ["reflink", "copy_file_range"]],
                         ids=["as the filesystem allows", "no reflink", "neither reflink nor copy_file_range"])
def test_clone_copies_every_byte_whichever_way_the_filesystem_allows(tmp_path, monkeypatch, refused):
    import errno
    import fcntl

    from celtex.graph import deliver

    data = os.urandom(3 << 20)
    (tmp_path / "src").write_bytes(data)
    if "reflink" in refused:
        monkeypatch.setattr(fcntl, "ioctl", lambda *a: (_ for _ in ()).throw(OSError(errno.EOPNOTSUPP, "no")))
    if "copy_file_range" in refused:
        real = os.copy_file_range

        def half_then_fail(src, dst, count):  # fails after copying some: the copy starts over
            if os.lseek(src, 0, os.SEEK_CUR):
                raise OSError(errno.EXDEV, "cross-device")
            return real(src, dst, 1 << 20)
        monkeypatch.setattr(os, "copy_file_range", half_then_fail)
    with open(tmp_path / "src", "rb") as src, open(tmp_path / "dst", "xb") as dst:
        deliver.clone(src.fileno(), dst.fileno())
    assert (tmp_path / "dst").read_bytes() == data
