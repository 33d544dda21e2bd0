"""The Dask distributed executor: a plan's tasks as a Dask task graph on a farm.

DESIGN.md, "The engine contract", Executors. Each unit of work is a Dask task: one per
(node, frame) key by default, or, with ``batch``, one per batch of frames running that
batch's frame-specific tasks in order, while every task shared by several batches (a
frame-invariant stage) is a unit of its own, run once. Units depend on the units holding their
upstream keys, so the scheduler releases a unit as soon as its inputs are committed. A unit
runs :func:`celtex.graph.evaluate.run_serial` — the same per-frame evaluation as
``celtex frame`` — in a worker process that loaded the shot once, and returns
:class:`~celtex.graph.evaluate.Outcome` records (keys and statuses, never arrays); the files
go through the shared write-once cache, so a unit run twice, by a retry or by two clients at
once, is harmless.

The scheduler is a local cluster (one single-threaded worker process per core, on loopback,
each dying with the celtex process that started it: :func:`dask_setup`) or an existing one
at ``tcp://HOST:PORT`` whose workers see the shot and the cache on shared storage. A unit whose worker died is submitted again, with its downstream units, up to
``retries`` times; Dask's own ``retries=`` covers a unit that raised (a worker that could not
load the shot, say). A node failing at a frame is an Outcome, not an exception: it fails that
frame's downstream tasks only, and the other frames finish.
"""

from __future__ import annotations

import itertools
import os
import threading
import uuid
from collections import defaultdict
from contextlib import ExitStack
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from .cache import Cache
from .errors import MissingExtra, NodeFailure
from .evaluate import Outcome, Plan, Task, cached_outcome, run_serial
from .lifeline import die_with_parent
from .shot import Shot, load_shot

#: ``--scheduler`` value that starts a local cluster for the run.
LOCAL = "dask"


@dataclass
class Unit:
    """One Dask task: plan tasks run in order in one worker, and the units they read from."""

    name: str
    tasks: list[Task]
    deps: list[str] = field(default_factory=list)  # names of upstream units


def make_units(plan: Plan, batch: int | None) -> list[Unit]:
    """Group the plan's tasks into units, upstream units first.

    Without ``batch`` every task is a unit. With it the frames are cut into consecutive
    batches of ``batch`` frames; a task that only frames of one batch need (their own tasks
    and everything upstream of them, a neighbour frame's read through ``Input.frame_offset``
    included) joins that batch's unit, and a task several batches share gets a unit of its
    own. A shared task's upstream tasks are needed by all its frames, so they are shared too:
    batch units depend on shared units and never on each other, and the unit graph has no
    cycle (the warp of a batch's last frame, which the next batch's motion vectors read, is
    shared).
    """
    frames_of: dict[str, set[int]] = defaultdict(set)
    for frame, keys in plan.keys.items():
        stack = list(keys.values())
        while stack:
            key = stack.pop()
            if frame not in frames_of[key]:
                frames_of[key].add(frame)
                stack += plan.tasks[key].deps
    frames = sorted(plan.keys)
    size = batch or 1
    batch_of = {f: i // size for i, f in enumerate(frames)}
    unit_of: dict[str, str] = {}
    units: dict[str, Unit] = {}
    for key, task in plan.tasks.items():
        batches = {batch_of[f] for f in frames_of[key]}
        if batch and len(batches) == 1:
            members = frames[size * batches.pop():][:size]
            name = f"frames-{members[0]}-{members[-1]}"
        else:
            name = f"{task.node_type}-{key}"
        unit_of[key] = name
        unit = units.setdefault(name, Unit(name, []))
        unit.tasks.append(task)
        unit.deps += [unit_of[d] for d in task.deps if unit_of[d] != name and unit_of[d] not in unit.deps]
    order: list[str] = []

    def visit(name: str) -> None:  # batch units come after the shared units they read from
        if name not in order:
            for dep in units[name].deps:
                visit(dep)
            order.append(name)

    for name in units:
        visit(name)
    return [units[n] for n in order]


def dask_setup(worker) -> None:
    """Dask's preload hook, run in each worker process of the local cluster as it starts:
    the worker exits when the celtex process (its parent; the cluster's nannies run in it) dies."""
    die_with_parent(os.getppid())


_LOCK = threading.Lock()  # one unit at a time per worker process: USD and GL state are per process


@lru_cache(maxsize=4)
def _loaded(shot_path: str, cache_dir: str, run: str) -> tuple[Shot, Cache]:
    """The shot and cache, loaded once per worker process and run (a later run reloads edits)."""
    return load_shot(shot_path, cache_dir=cache_dir), Cache(Path(cache_dir))


def run_unit(shot_path: str, cache_dir: str, run: str, tasks: list[Task], *upstream: list[Outcome]) -> list[Outcome]:
    """The Dask task: run ``tasks`` in order, given the outcomes of the units they read from."""
    known = {o.key: o for outcomes in upstream for o in outcomes}
    with _LOCK:
        shot, cache = _loaded(shot_path, cache_dir, run)
        done = run_serial(shot, tasks, cache, upstream=known)
    return list(done.values())


def _lost(unit: Unit, status: str, cause: str) -> list[Outcome]:
    """Outcomes for a unit Dask could not run: failed with ``cause``, or skipped downstream."""
    return [Outcome(t.key, t.node, t.frame, status,
                    error=NodeFailure(t.node, t.node_type, t.frame, cause) if status == "failed" else None)
            for t in unit.tasks]


def run_dask(shot: Shot, plan: Plan, cache: Cache, progress, *, scheduler: str = LOCAL,
             workers: int | None = None, batch: int | None = None, retries: int = 0) -> dict[str, Outcome]:
    """Run the plan's tasks on a Dask cluster; ``progress`` sees every outcome as it arrives.

    Parameters
    ----------
    scheduler
        ``"dask"`` for a local cluster of ``workers`` processes (default: one per core), or the
        address of an existing scheduler (``tcp://HOST:PORT``).
    batch
        Frames per Dask task (default: a Dask task per node and frame).
    retries
        How many times a unit whose worker died, or that raised, is run again.
    """
    try:
        import dask
        from distributed import Client, KilledWorker, LocalCluster, as_completed
    except ImportError as exc:
        raise MissingExtra("--scheduler (Dask distributed)", "farm", exc) from None

    units = make_units(plan, batch)
    by_name = {u.name: u for u in units}
    dependents: dict[str, list[str]] = defaultdict(list)
    for u in units:
        for d in u.deps:
            dependents[d].append(u.name)
    outcomes: dict[str, Outcome] = {}
    finished: dict[str, list[Outcome]] = {}  # unit name -> its outcomes, once recorded
    run = uuid.uuid4().hex[:12]

    def record(name: str, results: list[Outcome]) -> None:
        finished[name] = results
        for o in results:
            outcomes[o.key] = o
            progress.update(o)

    for u in units:  # entries already committed need no worker, as in the local pool
        if all(d in finished for d in u.deps) and all(cache.lookup(t.node_type, t.key) is not None for t in u.tasks):
            record(u.name, [cached_outcome(t, cache.lookup(t.node_type, t.key)) for t in u.tasks])

    if len(finished) == len(units):
        return outcomes
    with ExitStack() as stack:
        if scheduler == LOCAL:
            # the local cluster is ours: a dying worker's unit is resubmitted by us alone, `retries` times
            stack.enter_context(dask.config.set({"distributed.scheduler.allowed-failures": 0}))
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                host="127.0.0.1", dashboard_address=":0", preload=[__name__]))
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(scheduler))  # OSError when unreachable in distributed.comm.timeouts.connect
        futures: dict[str, object] = {}  # unit name -> its current future
        unit_of: dict[str, str] = {}  # Dask key -> unit name
        deaths: dict[str, int] = defaultdict(int)  # unit name -> times its worker died under it
        submissions = itertools.count()
        pending = as_completed()

        def submit(name: str) -> None:
            unit = by_name[name]
            args = [finished[d] if d in finished else futures[d] for d in unit.deps]
            futures[name] = client.submit(run_unit, str(shot.path), str(cache.root), run, unit.tasks, *args,
                                          key=f"{name}-{run}-{next(submissions)}", retries=retries, pure=False)
            unit_of[futures[name].key] = name
            pending.add(futures[name])

        def downstream(name: str) -> list[str]:
            seen: list[str] = []
            stack_ = [name]
            while stack_:
                for d in dependents[stack_.pop()]:
                    if d not in seen and d not in finished:
                        seen.append(d)
                        stack_.append(d)
            return [u.name for u in units if u.name in seen]

        for u in units:
            if u.name not in finished:
                submit(u.name)
        for future in pending:
            name = unit_of[future.key]
            if futures.get(name) is not future:
                continue  # superseded by a resubmission
            if future.status == "finished":
                record(name, future.result())
                continue
            if not all(d in finished for d in by_name[name].deps):
                continue  # erred because an upstream unit did: that unit settles it
            exc = future.exception() if future.status == "error" else None
            if isinstance(exc, KilledWorker):
                deaths[name] += 1
                if deaths[name] <= retries:
                    for again in [name, *downstream(name)]:
                        submit(again)
                    continue
                cause = f"lost: the Dask worker running it died ({deaths[name]} attempt{'s' * (deaths[name] > 1)}, --retries {retries})"
            elif exc is None:
                cause = f"the Dask scheduler dropped it ({future.status})"
            else:
                cause = f"on the Dask worker: {type(exc).__name__}: {exc}"
            record(name, _lost(by_name[name], "failed", cause))
            for d in downstream(name):
                futures.pop(d).cancel()
                record(d, _lost(by_name[d], "skipped", ""))
    return outcomes
