"""Pull-based evaluation: plan the (node, frame) tasks by key, then run one task.

Planning walks the graph upstream-first for each frame and computes every node's key from
its declaration (see keys.py); tasks with equal keys are one task, so a frame-invariant
stage runs once per shot. An input read at another frame (``Input.frame_offset``, motion
vectors) makes the task depend on its upstream's task at that frame, planned with it, so
every executor runs the neighbour's upstream first. Running a task finds its committed
entry or computes it into temporary files and commits them. Everything an executor (in-process, process pool, Dask)
needs is a picklable :class:`Task`; it returns an :class:`Outcome`, not arrays.

A node type declared ``per_shot`` (a contact sheet: anything that needs the sequence) is
planned apart, by :func:`make_shot_plan`, once the per-frame tasks have run: one task over
every frame of the shot whose upstream entries are committed, keyed by those frames and
their upstream keys, so it runs again only when a frame is added or one of them changed.

Compute sees what the key covers and nothing else: the stage it is handed is the shot's
layer stack opened again with a population mask of the prims its ``prim`` parameters name
(:meth:`celtex.graph.shot.Shot.masked_stage`), so a prim it never declared is not there to
be read, and a result cannot go stale by reading one.

A task whose upstream failed is skipped (:func:`skipped_outcome`), unless the failure is only
on inputs its node declares ``fallible``: it then runs without them, told why
(``ctx.failures``), and its entry is keyed by those failures too (:func:`degraded_key`), so
it is never taken for the full result (the contact row drawn for a frame whose warp failed).
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .cache import Cache, Entry
from .declare import NodeType
from .errors import BadInput, NodeFailure
from .keys import hash_ingredients, node_ingredients
from .messages import NOTE, WARNING, Message, manifest_messages
from .provenance import writing_outputs
from .shot import Shot, upstream_closure


@dataclass(frozen=True)
class Task:
    key: str
    node: str
    node_type: str
    frame: int | None  # None: a per-shot node's one task
    ingredients: dict
    params: dict
    inputs: dict[str, list[tuple[str, str, str]]]  # input -> [(upstream type, key, output)], frame by frame when per-shot
    frames: tuple[int, ...] = ()  # the frames a per-shot task's inputs hold, in order
    fallible: tuple[str, ...] = ()  # inputs whose upstream may fail without skipping this task

    @property
    def deps(self) -> list[str]:
        return [key for wires in self.inputs.values() for _, key, _ in wires]


@dataclass
class Plan:
    tasks: dict[str, Task] = field(default_factory=dict)      # by key, upstream first
    keys: dict[int, dict[str, str]] = field(default_factory=dict)  # frame -> node -> key
    #: frames not asked for whose tasks a frame asked for reads (Input.frame_offset): frame -> node -> key
    read: dict[int, dict[str, str]] = field(default_factory=dict)
    shot_keys: dict[str, str] = field(default_factory=dict)   # per-shot node -> key
    failures: list[NodeFailure] = field(default_factory=list)  # frames that could not be planned


@dataclass
class Outcome:
    key: str
    node: str
    frame: int | None
    status: str  # "computed" | "cached" | "failed" | "skipped"
    seconds: float = 0.0
    messages: list[Message] = field(default_factory=list)  # the node's notes and warnings (messages.py)
    error: NodeFailure | None = None
    blocked_by: NodeFailure | None = None  # skipped: the upstream failure it waited on
    entry_key: str | None = None  # run without a failed fallible upstream: the key of its entry


def cached_outcome(task: Task, entry: Entry) -> Outcome:
    """A task found in the cache: its entry's messages are reported again."""
    return Outcome(task.key, task.node, task.frame, "cached", messages=manifest_messages(entry.manifest),
                   entry_key=entry.key if entry.key != task.key else None)


def upstream_failures(task: Task, outcomes: dict[str, Outcome]) -> dict[str, list[NodeFailure]]:
    """Per input of ``task``, the failures of its upstream tasks (for a skipped one, the
    failure it waited on); inputs whose upstream all succeeded, or ran elsewhere before
    (a per-shot task's earlier frames, committed), are absent."""
    failures: dict[str, list[NodeFailure]] = {}
    for name, wires in task.inputs.items():
        for _, key, _ in wires:
            upstream = outcomes.get(key)
            if upstream is not None and upstream.status in ("failed", "skipped"):
                failure = upstream.error or upstream.blocked_by or NodeFailure(
                    upstream.node, "", upstream.frame, "did not run")
                failures.setdefault(name, []).append(failure)
    return failures


def skipped_outcome(task: Task, failures: dict[str, list[NodeFailure]]) -> Outcome | None:
    """The outcome of a task an upstream failure stops, or None when it may run: nothing
    upstream failed, or only on its fallible inputs."""
    blocking = [f for name, fs in failures.items() if name not in task.fallible for f in fs]
    return Outcome(task.key, task.node, task.frame, "skipped", blocked_by=blocking[0]) if blocking else None


def degraded_key(task: Task, failures: dict[str, list[NodeFailure]]) -> str:
    """The key of a task's result made without its failed fallible inputs: its ingredients
    and the failures, so that it never stands for the full result."""
    return hash_ingredients({**task.ingredients,
                             "failed_upstream": {name: sorted(str(f) for f in fs) for name, fs in sorted(failures.items())}})


def needed_nodes(shot: Shot) -> list[str]:
    """The nodes the shot's outputs pull on (all nodes when it names no output), upstream first."""
    return upstream_of(shot, [o.node for o in shot.outputs]) if shot.outputs else list(shot.nodes)


def upstream_of(shot: Shot, paths: list[str]) -> list[str]:
    """``paths`` and every node they pull on, upstream first."""
    needed = upstream_closure(shot.nodes, paths)
    return [p for p in shot.nodes if p in needed]


def make_plan(shot: Shot, frames: list[int], cache: Cache, nodes: list[str] | None = None) -> Plan:
    """The per-frame tasks of ``frames`` for ``nodes`` (default: the per-frame nodes the
    shot's outputs need), keyed and deduplicated, upstream first.

    An input read at another frame (``Input.frame_offset``) takes its upstream's task at that
    frame, planned here too where that frame was not asked for (``Plan.read``): a render of
    frame N alone, a farm's ``celtex frame N``, computes the neighbours' upstream it needs. A
    frame that cannot be planned (an external file missing, at that frame or at a frame it
    reads) is left out of ``Plan.keys``, its failure listed once."""
    plan = Plan()
    if nodes is None:
        nodes = [p for p in needed_nodes(shot) if not shot.nodes[p].type.per_shot]
    planned: dict[int, dict[str, str | None]] = {}  # frame -> node -> key (None: could not be planned)
    for frame in frames:
        keys: dict[str, str] = {}
        for path in nodes:
            if (key := _key_at(shot, path, frame, cache, plan, planned)) is None:
                break
            keys[path] = key
        else:
            plan.keys[frame] = keys
    plan.read = {f: {n: k for n, k in by_node.items() if k is not None}
                 for f, by_node in sorted(planned.items()) if f not in plan.keys and f not in frames}
    return plan


def _key_at(shot: Shot, path: str, frame: int, cache: Cache, plan: Plan, planned: dict) -> str | None:
    """The key of ``path`` at ``frame``, planned into ``plan`` once (``planned`` remembers it:
    frame -> node -> key); None when it or its upstream cannot be planned. Plain functions,
    no closure: a closure calling itself is a reference cycle that would keep the shot's stage
    (and its layers, read again by the next load) alive until the garbage collector runs."""
    at = planned.setdefault(frame, {})
    if path not in at:
        at[path] = _plan_task(shot, path, frame, cache, plan, planned)
    return at[path]


def _plan_task(shot: Shot, path: str, frame: int, cache: Cache, plan: Plan, planned: dict) -> str | None:
    """Plan ``path`` at ``frame`` into ``plan``, its upstream first (:func:`_key_at`); its key,
    or None when it or its upstream cannot be planned (the failure is in ``plan``)."""
    node = shot.nodes[path]
    offsets = {i.name: i.frame_offset for i in node.type.inputs}
    inputs: dict[str, list[tuple[str, str, str]]] = {}
    for name, wires in node.wires.items():
        read_at = shot.neighbour(frame, offsets[name]) if offsets[name] else frame
        inputs[name] = []
        for w in wires if read_at is not None else ():
            if (upstream_key := _key_at(shot, w.node, read_at, cache, plan, planned)) is None:
                return None
            inputs[name].append((shot.nodes[w.node].type.name, upstream_key, w.output))
    upstream = {name: [f"{k}:{o}" for _, k, o in wires] for name, wires in inputs.items()}
    try:
        ingredients, params = node_ingredients(shot, node, frame, upstream, cache.digests.digest)
    except OSError as exc:
        plan.failures.append(NodeFailure(path, node.type.name, frame, exc.strerror or str(exc), file=exc.filename))
        return None
    key = hash_ingredients(ingredients)
    fallible = tuple(i.name for i in node.type.inputs if i.fallible)
    plan.tasks.setdefault(key, Task(key, path, node.type.name, frame, ingredients, params, inputs, fallible=fallible))
    return key


def make_shot_plan(shot: Shot, cache: Cache, known: dict[int, dict[str, str]]) -> Plan:
    """The per-shot tasks, planned after the per-frame ones ran: each per-shot node the
    shot's outputs need gets one task over the shot's frames whose upstream entries are all
    committed (frames not rendered yet, or that failed, are left out; a node with no such
    frame gets no task). ``known`` holds frame keys planned already; the other frames'
    upstream keys are planned here (a frame that cannot be planned is left out)."""
    plan = Plan()
    per_shot = [p for p in needed_nodes(shot) if shot.nodes[p].type.per_shot]
    if not per_shot:
        return plan
    upstream = [p for p in upstream_of(shot, per_shot) if not shot.nodes[p].type.per_shot]
    frame_keys = {**make_plan(shot, [f for f in shot.frames if f not in known], cache, upstream).keys, **known}
    for path in per_shot:
        node = shot.nodes[path]
        wires = [(name, w, shot.nodes[w.node].type.name) for name, ws in node.wires.items() for w in ws]
        frames = tuple(f for f in shot.frames if f in frame_keys
                       and all(cache.lookup(t, frame_keys[f][w.node]) is not None for _, w, t in wires))
        if not frames:
            continue
        inputs = {name: [(t, frame_keys[f][w.node], w.output) for f in frames for n, w, t in wires if n == name]
                  for name in node.wires}
        upstream_keys = {name: [f"{f}:{frame_keys[f][w.node]}:{w.output}" for f in frames for n, w, _ in wires if n == name]
                         for name in node.wires}
        ingredients, params = node_ingredients(shot, node, None, upstream_keys, cache.digests.digest, frames=list(frames))
        key = hash_ingredients(ingredients)
        plan.shot_keys[path] = key
        plan.tasks.setdefault(key, Task(key, path, node.type.name, None, ingredients, params, inputs, frames))
    return plan


def declared_prims(node_type: type[NodeType], params: dict[str, Any]) -> list[str]:
    """The prims a node declares it reads: the targets of its ``prim`` parameters."""
    return [params[p.name] for p in node_type.params if p.type == "prim" and params.get(p.name)]


@dataclass
class Context:
    """The :class:`celtex.graph.declare.ComputeContext` a node's compute sees."""

    node_path: str
    frame: float | None
    frames: list[int]
    params: dict[str, Any]
    inputs: dict[str, list[Path]]
    resolution: tuple[int, int]
    _outputs: dict[str, Path]
    _stage: Any
    messages: list[Message] = field(default_factory=list)
    failures: dict[str, list[str]] = field(default_factory=dict)

    def output(self, name: str) -> Path:
        return self._outputs[name]

    def stage(self):
        return self._stage

    def warn(self, text: str, where: tuple[float, float] | None = None, subject: str | None = None) -> None:
        self.messages.append(Message(WARNING, text, where, subject))

    def note(self, text: str, where: tuple[float, float] | None = None, subject: str | None = None) -> None:
        self.messages.append(Message(NOTE, text, where, subject))

    def log(self, message: str) -> None:
        self.note(message)


def compute_context(shot: Shot, task: Task, inputs: dict[str, list[Path]], outputs: dict[str, Path],
                    failures: dict[str, list[NodeFailure]] | None = None) -> Context:
    """What ``task``'s compute is handed: its resolved parameters, its upstream files, where
    to write, the shot's stage masked to the prims it declares, and why a fallible input is
    missing."""
    node = shot.nodes[task.node]
    stage = shot.masked_stage(declared_prims(node.type, task.params))
    frames = list(task.frames) if task.frame is None else [task.frame]
    return Context(task.node, task.frame, frames, task.params, inputs, shot.resolution, outputs, stage,
                   failures={name: [str(f) for f in fs] for name, fs in (failures or {}).items()})


def run_task(shot: Shot, task: Task, cache: Cache, failures: dict[str, list[NodeFailure]] | None = None) -> Outcome:
    """Find ``task``'s committed entry, or compute and commit it; ``failures`` are those of
    its fallible inputs' upstream tasks (:func:`upstream_failures`), run without them."""
    failures = failures or {}
    key = degraded_key(task, failures) if failures else task.key
    if (entry := cache.lookup(task.node_type, key)) is not None:
        return cached_outcome(task, entry)
    node = shot.nodes[task.node]
    inputs = {}
    for name, wires in task.inputs.items():
        entries = [(cache.lookup(t, k), o) for t, k, o in wires]
        if name in failures:
            entries = [(e, o) for e, o in entries if e is not None]
        if any(e is None for e, _ in entries):
            failure = NodeFailure(task.node, task.node_type, task.frame, f"upstream of inputs:{name} is not in the cache")
            return Outcome(task.key, task.node, task.frame, "failed", error=failure)
        inputs[name] = [e.files[o] for e, o in entries]
    written = {o.name: cache.temp_path(task.node_type, key, o.name, o.extension) for o in node.type.outputs}
    ctx = compute_context(shot, task, inputs, written, failures)
    start = time.perf_counter()
    try:
        with writing_outputs(node.type.name, node.type.version):
            node.type().compute(ctx)
        cache.commit(task.node_type, key, written, task.ingredients, messages=[m.to_json() for m in ctx.messages])
    except Exception as exc:  # any failure of a node is reported, never half-committed
        cache.discard(written)
        file = getattr(exc, "file", None) or getattr(exc, "filename", None)
        cause = str(exc) if isinstance(exc, (BadInput, OSError, ValueError)) else \
            f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=-3)}"
        failure = NodeFailure(task.node, task.node_type, task.frame, cause, file=str(file) if file else None)
        return Outcome(task.key, task.node, task.frame, "failed", time.perf_counter() - start, ctx.messages, failure)
    return Outcome(task.key, task.node, task.frame, "computed", time.perf_counter() - start, ctx.messages,
                   entry_key=key if key != task.key else None)


def run_serial(shot: Shot, tasks: list[Task], cache: Cache, on_outcome=None,
               upstream: dict[str, Outcome] | None = None) -> dict[str, Outcome]:
    """Run ``tasks`` (upstream first) in order in this process; a task whose upstream failed
    is skipped. ``upstream`` holds outcomes of tasks run elsewhere (a dependency in neither
    is an entry committed before, as a per-shot task's earlier frames); ``on_outcome(outcome)``
    sees each outcome as it comes (a progress bar)."""
    outcomes: dict[str, Outcome] = dict(upstream or {})
    for task in tasks:
        failures = upstream_failures(task, outcomes)
        outcome = skipped_outcome(task, failures) or run_task(shot, task, cache, failures)
        outcomes[task.key] = outcome
        if on_outcome is not None:
            on_outcome(outcome)
    return {task.key: outcomes[task.key] for task in tasks}


def pull(shot: Shot, frame: int, cache: Cache, nodes: list[str]) -> tuple[dict[str, Entry], list[Outcome]]:
    """The cache entries of ``nodes`` at ``frame``, had as a render has them (found, or
    computed and committed, with what they read), for commands that look at a stage's
    results (``celtex markers``); and the outcomes of the tasks. The first failure is raised."""
    plan = make_plan(shot, [frame], cache, nodes=upstream_of(shot, nodes))
    if plan.failures:
        raise plan.failures[0]
    outcomes = run_serial(shot, list(plan.tasks.values()), cache)
    for outcome in outcomes.values():
        if outcome.error is not None:
            raise outcome.error
    keys = plan.keys[frame]
    entries = {n: cache.lookup(shot.nodes[n].type.name, outcomes[keys[n]].entry_key or keys[n]) for n in nodes}
    return entries, list(outcomes.values())
