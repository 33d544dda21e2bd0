"""Pull-based evaluation: plan the (node, frame) tasks by key, then run one task.

Planning walks the graph upstream-first for each frame and computes every node's key from
its declaration (see keys.py); tasks with equal keys are one task, so a frame-invariant
stage runs once per shot. Running a task finds its committed entry or computes it into
temporary files and commits them. Everything an executor (in-process, process pool, Dask)
needs is a picklable :class:`Task`; it returns an :class:`Outcome`, not arrays.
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


def cached_outcome(task: Task, entry: Entry) -> Outcome:
    """A task found in the cache: its entry's messages are reported again."""
    return Outcome(task.key, task.node, task.frame, "cached", messages=manifest_messages(entry.manifest))


def needed_nodes(shot: Shot) -> list[str]:
    """The nodes the shot's outputs pull on (all nodes when it names no output), upstream first."""
    if not shot.outputs:
        return list(shot.nodes)
    needed: set[str] = set()
    stack = [o.node for o in shot.outputs]
    while stack:
        path = stack.pop()
        if path not in needed:
            needed.add(path)
            stack += shot.nodes[path].upstream()
    return [p for p in shot.nodes if p in needed]


def make_plan(shot: Shot, frames: list[int], cache: Cache) -> Plan:
    plan = Plan()
    nodes = needed_nodes(shot)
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
            plan.tasks.setdefault(key, Task(key, path, node.type.name, frame, ingredients, params, inputs))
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


def run_task(shot: Shot, task: Task, cache: Cache) -> Outcome:
    """Find ``task``'s committed entry, or compute and commit it."""
    if (entry := cache.lookup(task.node_type, task.key)) is not None:
        return cached_outcome(task, entry)
    node = shot.nodes[task.node]
    inputs = {}
    for name, wires in task.inputs.items():
        entries = [(cache.lookup(t, k), o) for t, k, o in wires]
        if any(e is None for e, _ in entries):
            failure = NodeFailure(task.node, task.node_type, task.frame, f"upstream of inputs:{name} is not in the cache")
            return Outcome(task.key, task.node, task.frame, "failed", error=failure)
        inputs[name] = [e.files[o] for e, o in entries]
    written = {o.name: cache.temp_path(task.node_type, task.key, o.name, o.extension) for o in node.type.outputs}
    ctx = Context(task.node, task.frame, task.params, inputs, shot.resolution, written, shot)
    start = time.perf_counter()
    try:
        node.type().compute(ctx)
        cache.commit(task.node_type, task.key, written, task.ingredients, messages=[m.to_json() for m in ctx.messages])
    except Exception as exc:  # any failure of a node is reported, never half-committed
        cache.discard(written)
        file = getattr(exc, "file", None) or getattr(exc, "filename", None)
        cause = str(exc) if isinstance(exc, (BadInput, OSError, ValueError)) else \
            f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=-3)}"
        failure = NodeFailure(task.node, task.node_type, task.frame, cause, file=str(file) if file else None)
        return Outcome(task.key, task.node, task.frame, "failed", time.perf_counter() - start, ctx.messages, failure)
    return Outcome(task.key, task.node, task.frame, "computed", time.perf_counter() - start, ctx.messages)


def evaluate_frame(shot: Shot, frame: int, cache: Cache) -> list[Outcome]:
    """One frame, in this process: plan it, then pull every task upstream-first."""
    plan = make_plan(shot, [frame], cache)
    if plan.failures:
        raise plan.failures[0]
    outcomes: dict[str, Outcome] = {}
    for task in plan.tasks.values():
        if any(outcomes[d].status in ("failed", "skipped") for d in task.deps):
            outcomes[task.key] = Outcome(task.key, task.node, frame, "skipped")
        else:
            outcomes[task.key] = run_task(shot, task, cache)
    return list(outcomes.values())
