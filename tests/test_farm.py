"""Farm rendering on Dask distributed (issue 7): the same keys and files as the local pool,
frames lost with a killed worker run again, two clients sharing one cache, a failing frame.

A LocalCluster of two single-threaded worker processes on 127.0.0.1 stands in for a farm; its
scheduler lets no task survive a worker's death on its own (allowed-failures 0), so what brings
a lost frame back is celtex's ``--retries``.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import dask
import pytest
from distributed import Client, LocalCluster
from sample_shots import copy_sample_shot
from test_engine import verify_cache
from toy_shot import write_toy_shot

from celtex.graph.cache import MANIFEST, TMP_PREFIX, Cache
from celtex.graph.cli import main
from celtex.graph.evaluate import make_plan
from celtex.graph.farm import make_units
from celtex.graph.shot import load_shot

CELTEX = [sys.executable, "-m", "celtex.graph.cli"]


@pytest.fixture(scope="module")
def cluster():
    # a killed worker's restart may take longer than the 15 s after which the cluster gives its
    # nanny up (distributed.deploy.lost-worker-timeout) on a loaded machine: seen at load 11 on 2 cores
    with dask.config.set({"distributed.scheduler.allowed-failures": 0, "distributed.deploy.lost-worker-timeout": "120s"}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=":0")
        with cluster, Client(cluster) as client:
            yield cluster.scheduler_address, client


def files(shot: Path) -> dict[str, bytes]:
    """Every cache entry's files (not the manifests, which say who wrote them) and every output."""
    folder = shot.parent
    paths = [p for p in (folder / ".celtex/cache").glob("[!.]*/*")  # node folders, not .locks
             if p.is_file() and not p.name.endswith(MANIFEST) and not p.name.startswith(TMP_PREFIX)]
    paths += [p for p in (folder / "render").rglob("*") if p.is_file()]
    return {str(p.relative_to(folder)): p.read_bytes() for p in paths}


def keys(shot: Path) -> set[str]:
    return {str(p.relative_to(shot.parent)) for p in (shot.parent / ".celtex/cache").rglob(f"*{MANIFEST}")}


def render(shot: Path, capsys, *extra) -> tuple[int, list[str], str]:
    """``celtex render`` in this process: exit code, the per-node summary lines, stderr."""
    capsys.readouterr()
    code = main(["render", str(shot), "--quiet", *extra])
    out, err = capsys.readouterr()
    return code, sorted(line for line in out.splitlines() if line.startswith("  /Graph/")), err


def test_toy_shot_on_dask_gives_the_pool_keys_files_and_summary(tmp_path, cluster, capsys):
    address, _ = cluster
    runs = {"pool": ["--workers", "2"], "dask": ["--scheduler", address],
            "batch": ["--scheduler", address, "--batch", "3"], "local": ["--scheduler", "dask", "--workers", "2"]}
    shots = {name: write_toy_shot(tmp_path / name, frames=5) for name in runs}
    summaries = {}
    for name, extra in runs.items():
        code, summaries[name], err = render(shots[name], capsys, *extra)
        assert code == 0, err
    # frame-invariant stages ran once; the frame-varying ones once a frame
    assert summaries["pool"] == ["  /Graph/Scale                     1 computed",
                                 "  /Graph/Source                    1 computed",
                                 "  /Graph/Source2                   5 computed",
                                 "  /Graph/Sum                       5 computed"]
    reference = files(shots["pool"])
    assert len(reference) == 1 + 1 + 5 + 2 * 5 + 5  # entries' files, and the five outputs
    for name in runs:
        assert summaries[name] == summaries["pool"], name
        assert keys(shots[name]) == keys(shots["pool"]), name
        assert files(shots[name]) == reference, name
    # a second run finds everything, without a worker
    code, summary, _ = render(shots["dask"], capsys, "--scheduler", address, "--batch", "2")
    assert code == 0 and all(line.endswith("cached") for line in summary)


def test_a_node_that_runs_once_per_shot_runs_once_after_the_frames_on_dask(tmp_path, cluster, capsys):
    address, _ = cluster
    shots = {name: write_toy_shot(tmp_path / name, frames=4, per_shot=True) for name in ("pool", "dask")}
    summaries = {}
    for name, extra in (("pool", ["--workers", "2"]), ("dask", ["--scheduler", address, "--batch", "2"])):
        code, summaries[name], err = render(shots[name], capsys, *extra)
        assert code == 0, err
    assert "  /Graph/Total                     1 computed" in summaries["dask"]
    assert summaries["dask"] == summaries["pool"]
    assert files(shots["dask"]) == files(shots["pool"])
    assert json.loads((shots["dask"].parent / "render/toy_total.json").read_text())["frames"] == [1, 2, 3, 4]


def test_inputs_read_at_other_frames_give_the_same_keys_and_files_on_every_executor(tmp_path, cluster, capsys):
    """The toy Change reads Source2 at N-1 and N+1: batches of 2 and 3 cut through those reads,
    and a render of frames 2-3 alone computes frames 1 and 4 of Source2 on every executor."""
    address, _ = cluster
    runs = {"serial": [], "pool": ["--workers", "2"], "dask": ["--scheduler", address],
            "batch2": ["--scheduler", address, "--batch", "2"], "batch3": ["--scheduler", address, "--batch", "3"]}
    for frames in ("1-5", "2-3"):
        shots = {name: write_toy_shot(tmp_path / frames / name, frames=5, neighbours=True) for name in runs}
        summaries = {}
        for name, extra in runs.items():
            code, summaries[name], err = render(shots[name], capsys, "--frames", frames, *extra)
            assert code == 0, err
        reference = files(shots["serial"])
        for name in runs:
            assert summaries[name] == summaries["serial"], (frames, name)
            assert keys(shots[name]) == keys(shots["serial"]), (frames, name)
            assert files(shots[name]) == reference, (frames, name)
    assert "  /Graph/Source2                   4 computed" in summaries["serial"]  # frames 1-4 for 2-3
    assert sorted(p for p in reference if p.startswith("render/toy_change")) == [
        "render/toy_change.0002.json", "render/toy_change.0003.json"]


def test_ball_on_dask_in_batches_is_byte_identical_to_the_pool(tmp_path, cluster, capsys):
    """With the motion vectors: frame 2's read the warp of frame 3, in the next batch, and
    frame 3's the warp of frame 4, which no frame rendered has."""
    from sample_shots import add_output

    address, _ = cluster
    shots = {}
    for name in ("pool", "dask"):
        shots[name] = copy_sample_shot("ball", tmp_path / name)
        add_output(shots[name], "MotionVectors", "/Graph/MotionVectors.outputs:vectors", "render/ball_vectors.####.exr")
    code, pool_summary, err = render(shots["pool"], capsys, "--frames", "1-3", "--workers", "2")
    assert code == 0, err
    code, dask_summary, err = render(shots["dask"], capsys, "--frames", "1-3", "--scheduler", address, "--batch", "2")
    assert code == 0, err
    assert dask_summary == pool_summary
    assert keys(shots["dask"]) == keys(shots["pool"])
    reference = files(shots["pool"])
    assert sum(name.endswith(".exr") for name in reference) >= 3 + 3  # cache entries and render/ball.####.exr
    assert sum(name.startswith("render/ball_vectors.") for name in reference) == 3
    assert "  /Graph/Warp                      4 computed" in pool_summary
    assert files(shots["dask"]) == reference


def _start(*args) -> subprocess.Popen:
    return subprocess.Popen([*CELTEX, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def wait_for_holder(gate: Path, proc) -> int:
    """Poll (a minute at most) until a worker announces it holds at the gate, half-way
    through writing; its process id. Fails if the render ends first."""
    for _ in range(1200):
        waiting = sorted(gate.parent.glob(f"{gate.name}.*.waiting"))
        if waiting:
            return int(waiting[0].name.split(".")[-2])
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    pytest.fail("no worker reached the gate")


@pytest.mark.parametrize("retries", [2, 0])
def test_killing_a_worker_mid_frame_loses_nothing_with_retries(tmp_path, cluster, retries):
    address, client = cluster
    gate = tmp_path / "gate"  # each frame's sum waits half-way through writing until it exists
    shot = write_toy_shot(tmp_path / "s", frames=4, hold=str(gate))
    proc = _start("render", str(shot), "--quiet", "--scheduler", address, "--retries", str(retries))
    pid = wait_for_holder(gate, proc)
    os.kill(pid, signal.SIGKILL)  # the worker process half-way through writing a frame's sum
    gate.touch()  # the other frames go on
    out, err = proc.communicate(timeout=120)
    rendered = {int(p.name.split(".")[1]): json.loads(p.read_text())["value"] for p in (shot.parent / "render").glob("toy.*.json")}
    assert all(value == 6 + 10 * f + f for f, value in rendered.items())
    if retries:
        assert proc.returncode == 0, err
        assert sorted(rendered) == [1, 2, 3, 4]
        assert verify_cache(shot.parent / ".celtex/cache") == 1 + 1 + 4 + 4
    else:  # the frames Dask had given the dead worker (running or queued) fail; the others finish
        assert proc.returncode == 1, err
        lost = {int(f) for f in re.findall(r"node /Graph/Sum \(toy_sum\) failed at frame (\d): lost: the Dask "
                                           r"worker running it died \(1 attempt, --retries 0\)", err)}
        assert lost and not lost & set(rendered) and lost | set(rendered) == {1, 2, 3, 4}
        assert verify_cache(shot.parent / ".celtex/cache") == 1 + 1 + 4 + len(rendered)
    client.wait_for_workers(2, timeout=60)  # the nanny restarts the killed worker


def test_two_clients_render_one_shot_into_one_cache_at_once(tmp_path, cluster):
    address, _ = cluster
    shot = write_toy_shot(tmp_path / "s", frames=6, sleep=0.05)
    procs = [_start("render", str(shot), "--quiet", "--scheduler", address, *extra)
             for extra in ([], ["--batch", "2"])]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        assert "6 computed" in out or "cached" in out
    cache_root = shot.parent / ".celtex/cache"
    assert verify_cache(cache_root) == 1 + 1 + 6 + 6
    assert not list(cache_root.rglob(f"{TMP_PREFIX}*"))
    for f in range(1, 7):
        assert json.loads((shot.parent / f"render/toy.{f:04d}.json").read_text())["value"] == 6 + 10 * f + f


def test_a_frame_that_raises_fails_alone_and_the_exit_code_says_so(tmp_path, cluster, capsys):
    address, _ = cluster
    shot = write_toy_shot(tmp_path / "s", frames=4, fail_frame=2)
    code, summary, err = render(shot, capsys, "--scheduler", address, "--batch", "2")
    assert code == 1
    assert "celtex: error: node /Graph/Sum (toy_sum) failed at frame 2: toy failure on frame 2" in err
    assert "  /Graph/Sum                       3 computed, 1 failed" in summary
    assert sorted(p.name for p in (shot.parent / "render").iterdir()) == ["toy.0001.json", "toy.0003.json", "toy.0004.json"]


def test_an_unreachable_scheduler_or_a_batch_without_one_is_a_usage_error(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "s", frames=2)
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["render", str(shot), "--quiet", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:1" in capsys.readouterr().err
    assert main(["render", str(shot), "--quiet", "--batch", "2"]) == 2
    assert "go with --scheduler" in capsys.readouterr().err
    assert not (shot.parent / "render").exists()


def test_batches_hold_frame_specific_tasks_and_shared_stages_are_units_of_their_own(tmp_path):
    shot = load_shot(write_toy_shot(tmp_path / "s", frames=5))
    plan = make_plan(shot, shot.frames, Cache(shot.cache_dir))
    units = make_units(plan, 2)
    names = [u.name.split("-")[0] if not u.name.startswith("frames") else u.name for u in units]
    assert names == ["toy_source", "toy_scale", "frames-1-2", "frames-3-4", "frames-5-5"]
    for unit in units[2:]:  # Source2 and Sum of each of its frames, upstream first
        assert [(t.node, t.frame) for t in unit.tasks] == [
            (n, f) for f in range(int(unit.name.split("-")[1]), int(unit.name.split("-")[2]) + 1)
            for n in ("/Graph/Source2", "/Graph/Sum")]
        assert unit.deps == [units[1].name]  # Sum reads the shared Scale (which reads Source)
    assert units[1].deps == [units[0].name] and not units[0].deps
    assert len(make_units(plan, None)) == len(plan.tasks) == 1 + 1 + 5 + 5


def test_a_task_a_neighbouring_batch_reads_is_a_unit_of_its_own(tmp_path):
    """Change on frame 2 reads Source2 on frame 3, in the next batch (and frame 3's on frame 2):
    those two are shared units, which the batches depend on; frame 4's Source2, which only
    its own batch reads, stays in it. No batch depends on another."""
    shot = load_shot(write_toy_shot(tmp_path / "s", frames=4, neighbours=True))
    plan = make_plan(shot, shot.frames, Cache(shot.cache_dir))
    units = make_units(plan, 2)
    shared = {(t.node, t.frame) for u in units if not u.name.startswith("frames") for t in u.tasks}
    assert {("/Graph/Source2", 2), ("/Graph/Source2", 3)} <= shared
    assert ("/Graph/Source2", 1) not in shared and ("/Graph/Source2", 4) not in shared
    order = [u.name for u in units]
    for unit in units:
        assert all(order.index(d) < order.index(unit.name) for d in unit.deps)  # upstream first
        if unit.name.startswith("frames"):
            assert not any(d.startswith("frames") for d in unit.deps), unit.name
