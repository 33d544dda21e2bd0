"""Pull-based evaluation: plan the (node, frame) tasks by key, then run one task.

Planning walks the graph upstream-first for each frame and computes every node's key from
its declaration (see keys.py); tasks with equal keys are one task, so a frame-invariant
stage runs once per shot. Running a task finds its committed entry or computes it into
temporary files and commits them. Everything an executor (in-process, process pool, Dask)
needs is a picklable :class:`Task`; it returns an :class:`Outcome`, not arrays.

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
from .errors import BadInput, NodeFailure
from .keys import hash_ingredients, node_ingredients
from .messages import NOTE, WARNING, Message, manifest_messages
from .shot import Shot


@dataclass(frozen=True)
class Task:
    key: str
    node: str
    node_type: str
    frame: int
    ingredients: dict
    params: dict
    inputs: dict[str, list[tuple[str, str, str]]]  # input -> [(upstream type, key, output)]
    fallible: tuple[str, ...] = ()  # inputs whose upstream may fail without skipping this task

    @property
    def deps(self) -> list[str]:
        return [key for wires in self.inputs.values() for _, key, _ in wires]


@dataclass
class Plan:
    tasks: dict[str, Task] = field(default_factory=dict)      # by key, upstream first
    keys: dict[int, dict[str, str]] = field(default_factory=dict)  # frame -> node -> key
    failures: list[NodeFailure] = field(default_factory=list)  # frames that could not be planned


@dataclass
class Outcome:
    key: str
    node: str
    frame: int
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
    failure it waited on); inputs whose upstream all succeeded are absent."""
    failures: dict[str, list[NodeFailure]] = {}
    for name, wires in task.inputs.items():
        for _, key, _ in wires:
            upstream = outcomes[key]
            if upstream.status in ("failed", "skipped"):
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


def needed_nodes(shot: Shot, targets: list[str] | None = None) -> list[str]:
    """The nodes the shot's outputs (or ``targets``) pull on, upstream first; all nodes when
    the shot names no output."""
    if targets is None and not shot.outputs:
        return list(shot.nodes)
    needed: set[str] = set()
    stack = list(targets) if targets is not None else [o.node for o in shot.outputs]
    while stack:
        path = stack.pop()
        if path not in needed:
            needed.add(path)
            stack += shot.nodes[path].upstream()
    return [p for p in shot.nodes if p in needed]


def make_plan(shot: Shot, frames: list[int], cache: Cache, targets: list[str] | None = None) -> Plan:
    """The tasks of ``frames`` for the shot's outputs (or the nodes ``targets``) and what they read."""
    plan = Plan()
    nodes = needed_nodes(shot, targets)
    for frame in frames:
        keys: dict[str, str] = {}
        for path in nodes:
            node = shot.nodes[path]
            inputs = {name: [(shot.nodes[w.node].type.name, keys[w.node], w.output) for w in wires]
                      for name, wires in node.wires.items()}
            upstream = {name: [f"{k}:{o}" for _, k, o in wires] for name, wires in inputs.items()}
            try:
                ingredients, params = node_ingredients(shot, node, frame, upstream, cache.digests.digest)
            except OSError as exc:
                plan.failures.append(NodeFailure(path, node.type.name, frame, exc.strerror or str(exc), file=exc.filename))
                break
            key = hash_ingredients(ingredients)
            keys[path] = key
            fallible = tuple(i.name for i in node.type.inputs if i.fallible)
            plan.tasks.setdefault(key, Task(key, path, node.type.name, frame, ingredients, params, inputs, fallible))
        else:
            plan.keys[frame] = keys
    return plan


@dataclass
class Context:
    """The :class:`celtex.graph.declare.ComputeContext` a node's compute sees."""

    node_path: str
    frame: float
    params: dict[str, Any]
    inputs: dict[str, list[Path]]
    resolution: tuple[int, int]
    _outputs: dict[str, Path]
    _shot: Shot
    messages: list[Message] = field(default_factory=list)
    failures: dict[str, list[str]] = field(default_factory=dict)

    def output(self, name: str) -> Path:
        return self._outputs[name]

    def stage(self):
        return self._shot.stage

    def warn(self, text: str, where: tuple[float, float] | None = None, subject: str | None = None) -> None:
        self.messages.append(Message(WARNING, text, where, subject))

    def note(self, text: str, where: tuple[float, float] | None = None, subject: str | None = None) -> None:
        self.messages.append(Message(NOTE, text, where, subject))

    def log(self, message: str) -> None:
        self.note(message)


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
    ctx = Context(task.node, task.frame, task.params, inputs, shot.resolution, written, shot,
                  failures={name: [str(f) for f in fs] for name, fs in failures.items()})
    start = time.perf_counter()
    try:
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


def _run_in_order(shot: Shot, plan: Plan, cache: Cache) -> dict[str, Outcome]:
    outcomes: dict[str, Outcome] = {}
    for task in plan.tasks.values():
        failures = upstream_failures(task, outcomes)
        outcomes[task.key] = skipped_outcome(task, failures) or run_task(shot, task, cache, failures)
    return outcomes


def evaluate_frame(shot: Shot, frame: int, cache: Cache) -> list[Outcome]:
    """One frame, in this process: plan it, then pull every task upstream-first."""
    plan = make_plan(shot, [frame], cache)
    if plan.failures:
        raise plan.failures[0]
    return list(_run_in_order(shot, plan, cache).values())


def pull(shot: Shot, frame: int, cache: Cache, nodes: list[str]) -> tuple[dict[str, Entry], list[Outcome]]:
    """The cache entries of ``nodes`` at ``frame``, had as a render has them (found, or
    computed and committed, with what they read), for commands that look at a stage's
    results (``celtex markers``); and the outcomes of the tasks. The first failure is raised."""
    plan = make_plan(shot, [frame], cache, targets=nodes)
    if plan.failures:
        raise plan.failures[0]
    outcomes = _run_in_order(shot, plan, cache)
    for outcome in outcomes.values():
        if outcome.error is not None:
            raise outcome.error
    keys = plan.keys[frame]
    entries = {n: cache.lookup(shot.nodes[n].type.name, outcomes[keys[n]].entry_key or keys[n]) for n in nodes}
    return entries, list(outcomes.values())
