"""No orphans: the processes a render starts die with it, however it is killed.

SIGKILL of the ``celtex`` process alone (not its process group: nothing is left to forward
a signal) must take its pool workers, its local Dask cluster's workers and
multiprocessing's resource tracker with it within the 5 s the issue allows. The process
tree is read from /proc, so these run on Linux.
"""

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from test_engine import CELTEX, wait_until_writing
from toy_shot import write_toy_shot

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")


def _stat(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def descendants(pid: int) -> dict[int, str]:
    """Every process below ``pid``, with its command line."""
    parent = {int(p.name): int(s[1]) for p in Path("/proc").iterdir() if p.name.isdigit() and (s := _stat(int(p.name)))}
    found, todo = {}, [pid]
    while todo:
        current = todo.pop()
        for child in [c for c, pp in parent.items() if pp == current]:
            try:
                found[child] = Path(f"/proc/{child}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            todo.append(child)
    return found


def alive(pid: int) -> bool:
    s = _stat(pid)
    return s is not None and s[0] != "Z"  # a zombie has exited (in a container nobody may reap it)


@pytest.mark.parametrize("executor", [["--workers", "2"], ["--scheduler", "dask", "--workers", "2"]],
                         ids=["process pool", "local dask cluster"])
def test_no_worker_outlives_a_killed_render(tmp_path, executor):
    if "dask" in executor:
        pytest.importorskip("distributed")
    shot = write_toy_shot(tmp_path / "s", frames=4, sleep=30.0)
    proc = subprocess.Popen([*CELTEX, "render", str(shot), "--quiet", *executor],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    wait_until_writing(shot.parent / ".celtex/cache/toy_sum", proc)  # busy workers, mid-task
    children = descendants(proc.pid)
    workers = [c for c, cmd in children.items() if "spawn_main" in cmd]
    assert len(workers) == 2 and any("resource_tracker" in cmd for cmd in children.values()), children
    os.kill(proc.pid, signal.SIGKILL)  # the render alone
    proc.wait()
    for _ in range(50):  # the budget: 5 s
        if not any(alive(c) for c in children):
            break
        time.sleep(0.1)
    left = {c: cmd for c, cmd in children.items() if alive(c)}
    for c in left:
        os.kill(c, signal.SIGKILL)  # do not leave them to the rest of the suite
    assert not left, f"still running 5 s after the render was killed: {left}"
