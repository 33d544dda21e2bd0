"""The engine: incremental re-evaluation, the write-once cache, validation, exit codes.

Run on the toy node types of tests/toy_nodes.py through the real CLI entry point.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from toy_nodes import ToyScale
from toy_shot import write_toy_shot

from celtex.graph.cache import MANIFEST, TMP_PREFIX, Cache
from celtex.graph.cli import main

CELTEX = [sys.executable, "-m", "celtex.graph.cli"]


def explain(shot: Path, capsys, *extra) -> dict[tuple[int, str], str]:
    """Run ``celtex render --explain`` and return {(frame, node name): status}."""
    capsys.readouterr()
    assert main(["render", str(shot), "--explain", "--quiet", *extra]) == 0
    out = capsys.readouterr().out
    rows = re.findall(r"^frame +(\d+) +/Graph/(\w+) +(\w+)", out, flags=re.M)
    return {(int(f), n): s for f, n, s in rows}


def recomputed(statuses) -> set[tuple[int, str]]:
    return {k for k, s in statuses.items() if s in ("computed", "shared")}


def verify_cache(root: Path) -> int:
    """Every committed manifest's files exist with its sizes and digests; returns the count."""
    cache = Cache(root)
    entries = list(cache.entries())
    for node_type, key, _ in entries:
        assert cache.lookup(node_type, key) is not None, f"{node_type}/{key} does not verify"
    return len(entries)


@pytest.fixture
def shot(tmp_path) -> Path:
    return write_toy_shot(tmp_path / "shot", frames=4)


def test_second_render_computes_nothing(shot, capsys):
    first = explain(shot, capsys)
    assert len(recomputed(first)) == 16
    assert recomputed(explain(shot, capsys)) == set()
    out = [json.loads((shot.parent / f"render/toy.{f:04d}.json").read_text())["value"] for f in range(1, 5)]
    assert out == [3 * 2 + 10 * f + f for f in range(1, 5)]  # scale(3) + source2(10 f) + frame


def test_frame_invariant_nodes_run_once_per_shot(shot, capsys):
    statuses = explain(shot, capsys)
    assert [statuses[f, "Scale"] for f in range(1, 5)] == ["computed", "shared", "shared", "shared"]
    assert all(statuses[f, "Sum"] == "computed" for f in range(1, 5))  # frame-varying


def test_a_frame_varying_node_runs_every_frame_even_when_nothing_it_reads_varies(tmp_path, capsys):
    """Source2 holds one value on every frame: it runs once for the shot, while Sum, a
    frame-varying type, still gets a key and a result of its own per frame."""
    shot = write_toy_shot(tmp_path / "shot", frames=4, samples={f: 10.0 for f in range(1, 5)})
    statuses = explain(shot, capsys)
    assert [statuses[f, "Source2"] for f in range(1, 5)] == ["computed", "shared", "shared", "shared"]
    assert all(statuses[f, "Sum"] == "computed" for f in range(1, 5))
    out = [json.loads((shot.parent / f"render/toy.{f:04d}.json").read_text())["value"] for f in range(1, 5)]
    assert out == [3 * 2 + 10 + f for f in range(1, 5)]


def test_one_time_sample_recomputes_only_that_frame_downstream(shot, capsys):
    explain(shot, capsys)
    graph = shot.parent / "graph.usda"
    graph.write_text(graph.read_text().replace("3: 30", "3: 31"))
    assert recomputed(explain(shot, capsys)) == {(3, "Source2"), (3, "Sum")}


def _changes(shot: Path) -> list[tuple]:
    """The toy Change node's (previous, src, next) on every frame delivered."""
    out = [json.loads(p.read_text()) for p in sorted((shot.parent / "render").glob("toy_change.*.json"))]
    return [(o["previous"], o["src"], o["next"]) for o in out]


def test_an_input_read_at_another_frame_gets_the_neighbour_s_and_nothing_past_the_shot_s_ends(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=4, neighbours=True)
    assert main(["render", str(shot), "--quiet"]) == 0
    assert _changes(shot) == [(None, 10, 20), (10, 20, 30), (20, 30, 40), (30, 40, None)]
    capsys.readouterr()
    assert main(["graph", str(shot)]) == 0 and main(["nodes"]) == 0
    out = capsys.readouterr().out
    assert "    inputs:previous <- /Graph/Source2.outputs:data  (read at frame N-1)" in out
    assert "  input  next               number (json), read at frame N+1: the same wire at the frame after" in out


def test_a_time_sample_recomputes_the_neighbours_that_read_it_and_nothing_else(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=4, neighbours=True)
    explain(shot, capsys)
    graph = shot.parent / "graph.usda"
    graph.write_text(graph.read_text().replace("3: 30", "3: 31"))
    statuses = explain(shot, capsys)
    assert recomputed(statuses) == {(3, "Source2"), (3, "Sum"), (2, "Change"), (3, "Change"), (4, "Change")}
    assert _changes(shot) == [(None, 10, 20), (10, 20, 31), (20, 31, 40), (31, 40, None)]


def test_one_frame_computes_the_neighbour_frames_upstream_it_reads(tmp_path, capsys):
    """``celtex frame`` (a farm's task) on an empty cache: frame 2's Change reads Source2 on
    frames 1 and 3, which it computes, explains, and does not deliver."""
    shot = write_toy_shot(tmp_path / "shot", frames=4, neighbours=True)
    capsys.readouterr()
    assert main(["frame", str(shot), "2", "--explain", "--quiet"]) == 0
    out = capsys.readouterr().out
    for frame in (1, 3):
        assert f"frame    {frame}  /Graph/Source2                   computed (read by a neighbouring frame)" in out, out
    assert not re.search(r"^frame +[13] +/Graph/(Change|Sum)", out, flags=re.M)
    assert sorted(p.name for p in (shot.parent / "render").iterdir()) == ["toy.0002.json", "toy_change.0002.json"]
    assert _changes(shot) == [(10, 20, 30)]
    statuses = explain(shot, capsys)  # the whole shot: frame 1's and 3's Source2 are found
    assert statuses[1, "Source2"] == statuses[3, "Source2"] == "found"


def test_a_shot_too_short_for_an_input_read_at_another_frame_is_invalid(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "shot", frames=1, neighbours=True)
    capsys.readouterr()
    assert main(["render", str(shot), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert ("/Graph/Change.inputs:previous (toy_change) is read at frame N-1, which no frame of the shot has "
            "(it has frame 1 only): toy_change needs a shot of 2 frames or more; lengthen the frame range or "
            "remove /Shot/Change") in err, err
    assert "/Graph/Change.inputs:next" in err and not (shot.parent / ".celtex").exists()


def test_frame_invariant_parameter_recomputes_node_and_downstream_on_all_frames(shot, capsys):
    explain(shot, capsys)
    graph = shot.parent / "graph.usda"
    graph.write_text(graph.read_text().replace("float inputs:gain = 2", "float inputs:gain = 5"))
    changed = recomputed(explain(shot, capsys))
    assert changed == {(f, "Scale") for f in range(1, 5)} | {(f, "Sum") for f in range(1, 5)}


def test_touching_a_file_recomputes_nothing_and_changing_it_recomputes_dependents(shot, capsys):
    explain(shot, capsys)
    data = shot.parent / "data" / "in.txt"
    later = time.time() + 5
    os.utime(data, (later, later))
    assert recomputed(explain(shot, capsys)) == set()
    data.write_text("changed")
    changed = recomputed(explain(shot, capsys))
    assert changed == {(f, n) for f in range(1, 5) for n in ("Source", "Scale", "Sum")}


def test_bumping_a_type_version_invalidates_it_and_downstream(shot, capsys, monkeypatch):
    explain(shot, capsys)
    monkeypatch.setattr(ToyScale, "version", 2)
    changed = recomputed(explain(shot, capsys))
    assert changed == {(f, n) for f in range(1, 5) for n in ("Scale", "Sum")}


def test_explain_names_the_changed_input(shot, capsys):
    explain(shot, capsys)
    graph = shot.parent / "graph.usda"
    graph.write_text(graph.read_text().replace("float inputs:gain = 2", "float inputs:gain = 5"))
    capsys.readouterr()
    main(["render", str(shot), "--explain", "--quiet", "--frames", "2"])
    out = capsys.readouterr().out
    assert re.search(r"frame +2 +/Graph/Scale +computed: inputs:gain 2\.0 -> 5\.0", out)
    assert re.search(r"frame +2 +/Graph/Sum +computed: upstream of inputs:items changed", out)


def test_damaged_entry_is_recomputed_never_returned(shot, capsys):
    explain(shot, capsys)
    cache_root = shot.parent / ".celtex" / "cache"
    victim = next((cache_root / "toy_sum").glob("*.data.json"))
    victim.chmod(0o644)  # entries are read-only; damage (a disk, a careless root) ignores that
    victim.write_text(victim.read_text()[:100])  # truncated in place
    statuses = explain(shot, capsys)
    assert len([k for k, s in statuses.items() if s == "computed"]) == 1
    assert verify_cache(cache_root) == 10
    for f in range(1, 5):
        json.loads((shot.parent / f"render/toy.{f:04d}.json").read_text())


def test_an_entry_damaged_in_place_at_the_same_size_is_recomputed_never_returned(shot, capsys):
    """Its size still matches the manifest: only the content digest can tell."""
    explain(shot, capsys)
    cache_root = shot.parent / ".celtex" / "cache"
    victim = sorted((cache_root / "toy_sum").glob("*.data.json"))[0]
    good = victim.read_bytes()
    frame = (int(json.loads(good)["value"]) - 3 * 2) // 11  # its value is 3 * 2 + 10 f + f
    damaged = good.replace(b'"pad": "x', b'"pad": "y', 1)
    assert len(damaged) == len(good) and damaged != good
    victim.write_bytes(damaged)
    statuses = explain(shot, capsys)
    assert [k for k, s in statuses.items() if s == "computed"] == [(frame, "Sum")]
    assert verify_cache(cache_root) == 10
    assert victim.read_bytes() == good  # recomputed into place
    quarantined = list((cache_root / ".quarantine" / "toy_sum").rglob(victim.name))
    assert [p.read_bytes() for p in quarantined] == [damaged]  # moved aside, not deleted
    assert json.loads((shot.parent / f"render/toy.{frame:04d}.json").read_text())["value"] == 3 * 2 + 11 * frame


def test_failing_frame_names_node_and_frame_and_other_frames_complete(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "s", frames=3, fail_frame=2)
    assert main(["render", str(shot), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "node /Graph/Sum (toy_sum) failed at frame 2: toy failure on frame 2" in err
    assert sorted(p.name for p in (shot.parent / "render").iterdir()) == ["toy.0001.json", "toy.0003.json"]


def test_missing_external_file_names_node_frame_and_file(shot, capsys):
    (shot.parent / "data" / "in.txt").unlink()
    assert main(["render", str(shot), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "node /Graph/Source (toy_source) failed at frame 1 reading" in err and "in.txt" in err


@pytest.mark.parametrize("edit, message", [
    (('uniform token node:type = "toy_scale"', 'uniform token node:type = "toy_nope"'),
     "/Graph/Scale.node:type: unknown node type 'toy_nope'"),
    (("</Graph/Source.outputs:data>", "</Graph/Source.outputs:missing>"),
     "/Graph/Scale.inputs:src: connection to missing output /Graph/Source.outputs:missing"),
    (("float inputs:gain = 2", 'string inputs:gain = "2"'),
     "/Graph/Scale.inputs:gain: wrong parameter type string, expected float"),
    (("float inputs:gain = 2", "float inputs:gain = 200"),
     "/Graph/Scale.inputs:gain: 200.0 is outside the range [0.0, 100.0]"),
    (("float inputs:gain = 2", "float inputs:gian = 2"),
     "/Graph/Scale.inputs:gian: toy_scale has no input or parameter 'gian'"),
    (('uniform token node:type = "toy_source"\n        float inputs:value = 3',
      'uniform token node:type = "toy_scale"\n        token inputs:src.connect = </Graph/Scale.outputs:data>'),
     "cycle in the graph: /Graph/Scale.inputs:src -> /Graph/Source.inputs:src -> /Graph/Scale"),
])
def test_invalid_shot_fails_before_any_compute(shot, capsys, edit, message):
    graph = shot.parent / "graph.usda"
    text = graph.read_text()
    assert edit[0] in text
    graph.write_text(text.replace(edit[0], edit[1], 1))
    if "cycle" in message:  # a toy_scale has no file or label parameter
        graph.write_text(graph.read_text().replace("        asset inputs:file = @data/in.txt@\n", "", 1))
    assert main(["render", str(shot), "--quiet"]) == 2
    assert message in capsys.readouterr().err
    assert not (shot.parent / ".celtex").exists()


def test_frame_command_renders_one_frame(shot, capsys):
    assert main(["frame", str(shot), "3", "--quiet"]) == 0
    assert [p.name for p in (shot.parent / "render").iterdir()] == ["toy.0003.json"]
    assert main(["frame", str(shot), "9", "--quiet"]) == 2


def test_process_pool_gives_the_same_keys_and_files(tmp_path, capsys):
    serial = write_toy_shot(tmp_path / "a", frames=4)
    pooled = write_toy_shot(tmp_path / "b", frames=4)
    assert main(["render", str(serial), "--quiet"]) == 0
    assert main(["render", str(pooled), "--quiet", "--workers", "2"]) == 0
    files = lambda shot: {p.name: p.read_bytes() for p in (shot.parent / ".celtex/cache").rglob("*.json") if not p.name.endswith(MANIFEST)}  # noqa: E731
    assert files(serial) == files(pooled)


def wait_until_writing(folder: Path, proc) -> None:
    """Poll (a minute at most) until a temporary cache file appears in ``folder``: the render
    is then half-way through writing an output. Fails if the process ends first."""
    for _ in range(1200):
        if folder.exists() and any(p.name.startswith(TMP_PREFIX) for p in folder.iterdir()):
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    pytest.fail(f"the render never started writing in {folder}")


def _run_cli(*args, **kw):
    return subprocess.Popen([*CELTEX, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, **kw)


def test_sigkill_mid_write_leaves_nothing_a_later_run_would_read(tmp_path):
    shot = write_toy_shot(tmp_path / "s", frames=2, sleep=30.0)
    proc = _run_cli("render", str(shot), "--quiet")
    sum_dir = shot.parent / ".celtex/cache/toy_sum"
    wait_until_writing(sum_dir, proc)
    time.sleep(0.2)  # it is now sleeping half-way through writing an output
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not list(sum_dir.glob(f"*{MANIFEST}"))
    graph = shot.parent / "graph.usda"
    graph.write_text(graph.read_text().replace("float inputs:sleep = 30.0", "float inputs:sleep = 0.0"))
    again = subprocess.run([*CELTEX, "render", str(shot), "--quiet"], capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert verify_cache(shot.parent / ".celtex/cache") == 6


def test_two_renders_at_once_share_one_consistent_cache(tmp_path):
    shot = write_toy_shot(tmp_path / "s", frames=6, sleep=0.05)
    procs = [_run_cli("render", str(shot), "--quiet") for _ in range(2)]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    cache_root = shot.parent / ".celtex/cache"
    assert verify_cache(cache_root) == 1 + 1 + 6 + 6
    assert not [p for p in cache_root.rglob(f"{TMP_PREFIX}*")]
    for f in range(1, 7):
        assert json.loads((shot.parent / f"render/toy.{f:04d}.json").read_text())["value"] == 6 + 10 * f + f


def test_graph_command_and_dot(shot, capsys):
    assert main(["graph", str(shot)]) == 0
    out = capsys.readouterr().out
    assert "/Graph/Scale  (toy_scale v1)" in out and "inputs:src <- /Graph/Source.outputs:data" in out
    assert "varies in time: inputs:value" in out
    assert main(["graph", str(shot), "--dot"]) == 0
    dot = capsys.readouterr().out
    assert dot.startswith("digraph") and '"/Graph/Source" -> "/Graph/Scale"' in dot


def test_cache_info_and_gc_clear_debris(shot, capsys):
    main(["render", str(shot), "--quiet"])
    cache_root = shot.parent / ".celtex/cache"
    debris = cache_root / "toy_sum" / f"{TMP_PREFIX}dead.json"
    debris.write_text("half")
    old = time.time() - 7200
    os.utime(debris, (old, old))
    capsys.readouterr()
    assert main(["cache", "info", "--cache", str(cache_root)]) == 0
    assert re.search(r"toy_sum +4 entries", capsys.readouterr().out)
    assert main(["cache", "gc", "--cache", str(cache_root)]) == 0
    assert not debris.exists() and verify_cache(cache_root) == 10


def test_cache_gc_older_than_deletes_the_unused_entries_and_keeps_the_rest(shot, capsys):
    """``cache gc --older-than DAYS`` deletes the entries whose manifest was last read more
    than DAYS ago (manifest first, then files); recently used entries, a running render's
    young temporary files and a commit's young outputs stay; a later render recomputes
    exactly what was deleted."""
    explain(shot, capsys)
    cache_root = shot.parent / ".celtex" / "cache"
    now = time.time()
    sums = sorted((cache_root / "toy_sum").glob(f"*{MANIFEST}"))
    assert len(sums) == 4
    ages = {sums[0]: 10, sums[1]: 6, sums[2]: 4}  # days since last read; sums[3] was read just now
    for manifest, days in ages.items():
        os.utime(manifest, (now - days * 86400, manifest.stat().st_mtime))
    young_tmp = cache_root / "toy_sum" / f"{TMP_PREFIX}running.data.json"
    young_orphan = cache_root / "toy_sum" / f"{'f' * 32}.data.json"  # committing: no manifest yet
    for path in (young_tmp, young_orphan):
        path.write_text("being written")
    by_frame = {}
    for manifest in sums:
        key = manifest.name[: -len(MANIFEST)]
        by_frame[manifest] = (int(json.loads((cache_root / "toy_sum" / f"{key}.data.json").read_text())["value"]) - 6) // 11
    capsys.readouterr()
    assert main(["cache", "gc", "--cache", str(cache_root), "--older-than", "5"]) == 0
    assert "2 entries" in capsys.readouterr().out
    for manifest in sums:
        key = manifest.name[: -len(MANIFEST)]
        left = sorted(p.name for p in (cache_root / "toy_sum").glob(f"{key}.*"))
        if ages.get(manifest, 0) > 5:
            assert left == [], left
        else:
            assert left == [f"{key}.data.json", f"{key}.frame.json", f"{key}{MANIFEST}"], left
    # debris no running celtex holds goes whatever its age (a lock decides, not the clock)
    assert not young_tmp.exists() and not young_orphan.exists()
    assert verify_cache(cache_root) == 10 - 2
    deleted = {by_frame[m] for m, days in ages.items() if days > 5}
    assert recomputed(explain(shot, capsys)) == {(f, "Sum") for f in deleted}
    assert verify_cache(cache_root) == 10
