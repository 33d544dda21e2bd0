"""Executors: run a plan's tasks in this process or in a local process pool (or on Dask
distributed, see farm.py).

Tasks run as soon as their upstream tasks are done; a failed task fails only the tasks that
need it, so the other frames finish. Then the nodes that run once per shot (the contact
sheet) run in this process over every frame whose inputs are in the cache. Terminal outputs
are copied where the shot's ``CeltexOutput`` prims say (see deliver.py), and the history
that ``--explain`` compares against is updated. Pool workers die with the process that
started them (lifeline.py), so a killed render leaves no worker behind.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from collections import Counter, defaultdict
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from .cache import Cache
from .containment import check_outputs
from .deliver import deliver
from .errors import OutputFailure
from .evaluate import (
    Outcome, Plan, Task, cached_outcome, make_plan, make_shot_plan, needed_nodes, run_serial, run_task, skipped_outcome,
    upstream_failures,
)
from .farm import run_dask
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
    shot_outputs: list[Path] = field(default_factory=list)  # written (or kept) for nodes that run once per shot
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
        when = "once per shot" if outcome.frame is None else f"frame {outcome.frame}"
        text = (f"{self.done}/{self.total} tasks  computed {c['computed']}  cached {c['cached']}"
                f"  failed {c['failed']}" + (f"  skipped {c['skipped']}" if c["skipped"] else "")
                + f"  ({outcome.node} {when})")
        if self.tty:
            filled = int(30 * self.done / max(self.total, 1))
            self.stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {text}\x1b[K")
        elif (tenth := 10 * self.done // max(self.total, 1)) != self._last_tenth:
            self._last_tenth = tenth
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line on a terminal."""
        if self.enabled and self.tty and self.done:
            self.stream.write("\n")
            self.stream.flush()


_WORKER: dict = {}


def _init_worker(shot_path: str, cache_dir: str, parent: int) -> None:
    die_with_parent(parent)
    _WORKER["shot"] = load_shot(shot_path, cache_dir=cache_dir)
    _WORKER["cache"] = Cache(Path(cache_dir))


def _run_in_worker(task: Task, failures: dict) -> Outcome:
    return run_task(_WORKER["shot"], task, _WORKER["cache"], failures)


def run_pool(shot: Shot, tasks: list[Task], cache: Cache, progress: Progress, workers: int) -> dict[str, Outcome]:
    """Run tasks in ``workers`` spawned processes, each as soon as its dependencies are done
    (no processes are started when every task is in the cache already)."""
    if all(cache.lookup(t.node_type, t.key) is not None for t in tasks):
        return run_serial(shot, tasks, cache, progress.update)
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
                failures = upstream_failures(task, outcomes)
                if (skipped := skipped_outcome(task, failures)) is not None:
                    outcomes[key] = skipped
                    progress.update(outcomes[key])
                elif not failures and (entry := cache.lookup(task.node_type, key)) is not None:
                    outcomes[key] = cached_outcome(task, entry)
                    progress.update(outcomes[key])
                else:
                    running[pool.submit(_run_in_worker, task, failures)] = task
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
    for frame, keys in [*sorted(plan.keys.items()), (None, plan.shot_keys)]:
        for out in shot.outputs:
            key = keys.get(out.node)
            if key is None or outcomes[key].status not in ("computed", "cached"):
                continue
            entry = cache.lookup(shot.nodes[out.node].type.name, outcomes[key].entry_key or key)
            dest = shot.output_path(out, frame, out_dir)
            try:
                fresh = deliver(entry.files[out.output], entry.manifest["outputs"][out.output]["sha256"], dest,
                                cache.writer, cache.digests)
            except OSError as exc:
                failed.append(OutputFailure(out.prim, frame, str(dest), exc.strerror or str(exc)))
                continue
            (written if fresh else kept).append(dest)
    return written, kept, failed


def render(shot: Shot, frames: list[int], cache: Cache, *, workers: int | None = 1, out_dir: Path | None = None,
           progress: bool = True, explain=None, scheduler: str | None = None, batch: int | None = None,
           retries: int = 0, sheets: bool = True) -> RunReport:
    """Plan and run ``frames`` of ``shot``; ``explain(line)`` receives a line per node and frame.

    Without ``scheduler`` the tasks run in this process or a pool of ``workers`` processes;
    with it on Dask (``"dask"`` for a local cluster, or a scheduler address), ``batch``
    frames per Dask task, a task lost with its worker run again up to ``retries`` times
    (see :mod:`celtex.graph.farm`). Then, unless ``sheets`` is false (farm tasks, which
    finish frames on many machines at once), the nodes that run once per shot run here over
    every frame of the shot whose inputs are in the cache; ``frames`` empty runs only those.
    """
    check_outputs(shot, out_dir)
    plan = make_plan(shot, frames, cache)
    history = History(cache.root / "history.sqlite")
    tasks = list(plan.tasks.values())
    per_shot = sum(shot.nodes[p].type.per_shot for p in needed_nodes(shot)) if sheets else 0
    bar = Progress(len(tasks) + per_shot, enabled=progress)
    found_before = _explained_before(plan, cache, explain)
    start = time.perf_counter()
    if scheduler is not None:
        outcomes = run_dask(shot, plan, cache, bar, scheduler=scheduler, workers=workers, batch=batch, retries=retries)
    elif (workers or 1) <= 1:
        outcomes = run_serial(shot, tasks, cache, bar.update)
    else:
        outcomes = run_pool(shot, tasks, cache, bar, workers)
    report = RunReport(outcomes, plan)
    report.written, report.kept, report.unwritten = write_terminal_outputs(shot, plan, outcomes, cache, out_dir)
    if per_shot:
        shot_plan = make_shot_plan(shot, cache, plan.keys)
        found_before |= _explained_before(shot_plan, cache, explain)
        bar.total -= per_shot - len(shot_plan.tasks)  # a node with no frame in the cache has no task
        outcomes |= run_serial(shot, list(shot_plan.tasks.values()), cache, bar.update)
        shot_written, shot_kept, shot_failed = write_terminal_outputs(shot, shot_plan, outcomes, cache, out_dir)
        report.shot_outputs, report.unwritten = shot_written + shot_kept, report.unwritten + shot_failed
        plan.tasks |= shot_plan.tasks
        plan.shot_keys = shot_plan.shot_keys
    bar.close()
    if explain is not None:
        _explain(shot, plan, outcomes, found_before, history, explain)
    history.record(str(shot.path), plan)
    report.seconds = time.perf_counter() - start
    return report


def _explained_before(plan: Plan, cache: Cache, explain) -> set[str]:
    """For ``--explain``: the plan's keys already committed before the run."""
    if explain is None:
        return set()
    return {k for k, t in plan.tasks.items() if cache.lookup(t.node_type, k) is not None}


def _explain(shot: Shot, plan: Plan, outcomes: dict[str, Outcome], found_before: set[str], history: History,
             explain) -> None:
    """A line per node and frame (and per per-shot node): found, computed and why, or shared;
    then the tasks of frames not asked for that a neighbouring frame reads (``Plan.read``)."""
    rows = [(frame, node, key, "") for frame, keys in sorted(plan.keys.items()) for node, key in keys.items()]
    rows += [(frame, node, key, " (read by a neighbouring frame)") for frame, keys in plan.read.items()
             for node, key in keys.items()]
    for frame, node, key, read in rows + [(None, node, key, "") for node, key in plan.shot_keys.items()]:
        task = plan.tasks[key]
        status = "found" if key in found_before else outcomes[key].status
        if status == "computed" and task.frame != frame:
            status, why = "shared", f"same key as frame {task.frame} (does not vary in time)"
        elif status == "computed":
            why = explain_change(history.get(str(shot.path), node, frame), task.ingredients)
        else:
            why = ""
        when = "once/shot " if frame is None else f"frame {frame:>4}"
        explain(f"{when}  {node:<32} {status}{read}{': ' + why if why else ''}")
