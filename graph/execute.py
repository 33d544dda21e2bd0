"""Executors: run a plan's tasks in this process or in a local process pool (or on Dask
distributed, see farm.py).

Tasks run as soon as their upstream tasks are done; a failed task fails only the tasks that
need it, so the other frames finish. After the run, terminal outputs are copied where the
shot's ``CeltexOutput`` prims say (see deliver.py), and the history that ``--explain``
compares against is updated. Pool workers die with the process that started them
(lifeline.py), so a killed render leaves no worker behind.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
import uuid
from collections import Counter, defaultdict
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from .cache import Cache
from .containment import check_outputs
from .deliver import deliver
from .errors import OutputFailure
from .evaluate import Outcome, Plan, Task, make_plan, run_task
from .history import History, explain_change
from .lifeline import die_with_parent
from .shot import Shot, load_shot


@dataclass
class RunReport:
    outcomes: dict[str, Outcome]
    plan: Plan
    written: list[Path] = field(default_factory=list)  # outputs copied out of the cache
    kept: list[Path] = field(default_factory=list)  # outputs that held the entry's bytes already
    unwritten: list[OutputFailure] = field(default_factory=list)
    sheets: list[Path] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def failures(self):
        return self.plan.failures + [o.error for o in self.outcomes.values() if o.error is not None] + self.unwritten

    def counts(self) -> dict[str, Counter]:
        per_node: dict[str, Counter] = defaultdict(Counter)
        for o in self.outcomes.values():
            per_node[o.node][o.status] += 1
        return per_node


class Progress:
    """A one-line progress bar on a terminal; a line per tenth of the work otherwise."""

    def __init__(self, total: int, stream=None, enabled: bool = True) -> None:
        self.total, self.stream, self.enabled = total, stream or sys.stderr, enabled
        self.done = 0
        self.counts: Counter = Counter()
        self.tty = self.stream.isatty()
        self._last_tenth = -1

    def update(self, outcome: Outcome) -> None:
        self.done += 1
        self.counts[outcome.status] += 1
        if not self.enabled:
            return
        c = self.counts
        text = (f"{self.done}/{self.total} tasks  computed {c['computed']}  cached {c['cached']}"
                f"  failed {c['failed'] + c['skipped']}  ({outcome.node} frame {outcome.frame})")
        if self.tty:
            filled = int(30 * self.done / max(self.total, 1))
            self.stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {text}\x1b[K")
            if self.done == self.total:
                self.stream.write("\n")
        elif (tenth := 10 * self.done // max(self.total, 1)) != self._last_tenth:
            self._last_tenth = tenth
            self.stream.write(text + "\n")
        self.stream.flush()


def run_serial(shot: Shot, tasks: list[Task], cache: Cache, progress: Progress,
               upstream: dict[str, Outcome] | None = None) -> dict[str, Outcome]:
    """Run ``tasks`` in order in this process; ``upstream`` holds outcomes of tasks run elsewhere."""
    outcomes: dict[str, Outcome] = dict(upstream or {})
    for task in tasks:
        if any(outcomes[d].status in ("failed", "skipped") for d in task.deps):
            outcome = Outcome(task.key, task.node, task.frame, "skipped")
        else:
            outcome = run_task(shot, task, cache)
        outcomes[task.key] = outcome
        progress.update(outcome)
    return {task.key: outcomes[task.key] for task in tasks}


_WORKER: dict = {}


def _init_worker(shot_path: str, cache_dir: str, parent: int) -> None:
    die_with_parent(parent)
    _WORKER["shot"] = load_shot(shot_path, cache_dir=cache_dir)
    _WORKER["cache"] = Cache(Path(cache_dir))


def _run_in_worker(task: Task) -> Outcome:
    return run_task(_WORKER["shot"], task, _WORKER["cache"])


def run_pool(shot: Shot, tasks: list[Task], cache: Cache, progress: Progress, workers: int) -> dict[str, Outcome]:
    """Run tasks in ``workers`` spawned processes, each as soon as its dependencies are done
    (no processes are started when every task is in the cache already)."""
    if all(cache.lookup(t.node_type, t.key) is not None for t in tasks):
        return run_serial(shot, tasks, cache, progress)
    outcomes: dict[str, Outcome] = {}
    pending = {t.key: t for t in tasks}
    context = multiprocessing.get_context("spawn")  # no fork: USD and GL state stay per process
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker,
                             initargs=(str(shot.path), str(cache.root), os.getpid())) as pool:
        running, running_keys = {}, set()
        while pending or running:
            for key, task in list(pending.items()):
                if any(d in pending or d in running_keys for d in task.deps):
                    continue
                del pending[key]
                if any(outcomes[d].status in ("failed", "skipped") for d in task.deps):
                    outcomes[key] = Outcome(key, task.node, task.frame, "skipped")
                    progress.update(outcomes[key])
                elif cache.lookup(task.node_type, key) is not None:
                    outcomes[key] = Outcome(key, task.node, task.frame, "cached")
                    progress.update(outcomes[key])
                else:
                    running[pool.submit(_run_in_worker, task)] = task
                    running_keys.add(key)
            if not running:
                continue
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                task = running.pop(future)
                running_keys.discard(task.key)
                outcomes[task.key] = future.result()
                progress.update(outcomes[task.key])
    return outcomes


def write_terminal_outputs(shot: Shot, plan: Plan, outcomes: dict[str, Outcome], cache: Cache,
                           out_dir: Path | None) -> tuple[list[Path], list[Path], list[OutputFailure]]:
    """Copy each frame's terminal cache entries to the shot's output paths; returns the
    outputs written, those left alone (they held the entry's bytes already), and one failure
    per output that could not be written (the others still are)."""
    written, kept, failed = [], [], []
    for frame, keys in sorted(plan.keys.items()):
        for out in shot.outputs:
            key = keys[out.node]
            if outcomes[key].status not in ("computed", "cached"):
                continue
            entry = cache.lookup(shot.nodes[out.node].type.name, key)
            dest = shot.output_path(out, frame, out_dir)
            try:
                fresh = deliver(entry.files[out.output], entry.manifest["outputs"][out.output]["sha256"], dest,
                                cache.writer, cache.digests)
            except OSError as exc:
                failed.append(OutputFailure(out.prim, frame, str(dest), exc.strerror or str(exc)))
                continue
            (written if fresh else kept).append(dest)
    return written, kept, failed


def write_sheets(shot: Shot, out_dir: Path | None) -> list[Path]:
    """Stack every frame's file of each output that names a ``sheet`` into one image, top to
    bottom in frame order (frames not rendered yet are left out)."""
    import numpy as np
    import OpenImageIO as oiio

    written = []
    for out in (o for o in shot.outputs if o.sheet):
        frames = [p for f in shot.frames if (p := shot.output_path(out, f, out_dir)).exists()]
        if not frames:
            continue
        images = [oiio.ImageBuf(str(p)).get_pixels(oiio.UINT8) for p in frames]
        width = max(i.shape[1] for i in images)
        channels = max(i.shape[2] for i in images)
        padded = [np.pad(i, ((0, 0), (0, width - i.shape[1]), (0, channels - i.shape[2])), constant_values=255)
                  for i in images]
        sheet = np.ascontiguousarray(np.concatenate(padded, axis=0))
        dest = shot.output_path(out, None, out_dir)
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(f".{dest.name}.{uuid.uuid4().hex[:8]}{dest.suffix}")
        buf = oiio.ImageBuf(oiio.ImageSpec(sheet.shape[1], sheet.shape[0], sheet.shape[2], oiio.UINT8))
        buf.set_pixels(oiio.ROI(), sheet)
        try:
            if not buf.write(str(tmp)):
                raise OSError(f"cannot write the sheet {dest}: {buf.geterror()}")
            os.replace(tmp, dest)
        finally:
            tmp.unlink(missing_ok=True)  # no temporary survives a failed write
        written.append(dest)
    return written


def render(shot: Shot, frames: list[int], cache: Cache, *, workers: int | None = 1, out_dir: Path | None = None,
           progress: bool = True, explain=None, scheduler: str | None = None, batch: int | None = None,
           retries: int = 0, sheets: bool = True) -> RunReport:
    """Plan and run ``frames`` of ``shot``; ``explain(line)`` receives a line per node and frame.

    Without ``scheduler`` the tasks run in this process or a pool of ``workers`` processes;
    with it on Dask (``"dask"`` for a local cluster, or a scheduler address), ``batch``
    frames per Dask task, a task lost with its worker run again up to ``retries`` times
    (see :mod:`celtex.graph.farm`).
    """
    check_outputs(shot, out_dir)
    plan = make_plan(shot, frames, cache)
    history = History(cache.root / "history.sqlite")
    previous = {}
    if explain is not None:
        previous = {(f, n): history.get(str(shot.path), n, f) for f, keys in plan.keys.items() for n in keys}
        found_before = {k for k in plan.tasks if cache.lookup(plan.tasks[k].node_type, k) is not None}
    tasks = list(plan.tasks.values())
    bar = Progress(len(tasks), enabled=progress)
    start = time.perf_counter()
    if scheduler is not None:
        from .farm import run_dask

        outcomes = run_dask(shot, plan, cache, bar, scheduler=scheduler, workers=workers, batch=batch, retries=retries)
    elif (workers or 1) <= 1:
        outcomes = run_serial(shot, tasks, cache, bar)
    else:
        outcomes = run_pool(shot, tasks, cache, bar, workers)
    report = RunReport(outcomes, plan)
    report.written, report.kept, report.unwritten = write_terminal_outputs(shot, plan, outcomes, cache, out_dir)
    report.sheets = write_sheets(shot, out_dir) if sheets else []
    if explain is not None:
        for frame, keys in sorted(plan.keys.items()):
            for node, key in keys.items():
                task = plan.tasks[key]
                status = "found" if key in found_before else outcomes[key].status
                if status == "computed" and task.frame != frame:
                    status, why = "shared", f"same key as frame {task.frame} (does not vary in time)"
                elif status == "computed":
                    why = explain_change(previous[frame, node], task.ingredients)
                else:
                    why = ""
                explain(f"frame {frame:>4}  {node:<32} {status}{': ' + why if why else ''}")
    history.record(str(shot.path), plan)
    report.seconds = time.perf_counter() - start
    return report
