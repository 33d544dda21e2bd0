"""The node model: a node type declares its interface once, and everything derives from it.

A node type is a class deriving from :class:`NodeType` that declares, as class attributes,
its wired ``inputs`` (:class:`Input`), its ``params`` (:class:`Param`), its ``outputs``
(:class:`Output`), what it reads from outside the shot (``environment``, :class:`Environment`),
whether it is ``frame_varying``, and a ``version``. From that single
declaration celtex derives the USD codeless schema (``celtex schema``), the validation of
a shot's parameters and wires, the ``celtex nodes`` listing, and the cache key (Gaffer's
habit: the hash appends exactly what compute reads, so dependencies can never go stale).

Every output says what it carries with a :class:`WireKind` (ink, chains, markers, ...: what
the file means, and its file format), and every input the kinds it takes; a wire between
kinds that do not match is an invalid shot, found when it is loaded. Two outputs of the same
file format are not interchangeable (a silhouette's pixel chains are no warped mesh, though
both are USD layers), so the kind, not the format, decides.

An input may be read at another frame than the one the node runs at: ``frame_offset=-1``
takes the upstream output of the frame before, ``+1`` the frame after (motion vectors read the
warped model of both neighbours). Where that frame lies outside the shot's frame range the
input is empty (``ctx.inputs[name] == []``: absent, never clamped to the nearest frame, so a
node can tell the shot's first frame from a still one). The key holds the neighbour's upstream
key, and the node's ``prim`` parameters are hashed at each frame its inputs are read at, so a
node may read its prims (the camera) at those frames too; the engine plans, and any executor
computes, the neighbour frame's upstream even where only frame N was asked for.

A node type runs per frame, unless it is declared ``per_shot``: then it runs once per shot,
after its per-frame inputs, over every frame whose inputs are in the cache (the contact
sheet; later anything that needs the sequence). Its inputs come from per-frame nodes, one
file per frame, and its parameters hold for the whole shot.

``compute(ctx)`` receives a :class:`ComputeContext`: resolved parameter values, the paths
of the upstream files on its wires, a path to write each output to, and the shot's stage
masked to the prims its ``prim`` parameters name; it reports what a user must see with
``ctx.warn(text, where=(x, y), subject="outline")`` or ``ctx.note(...)``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

#: Parameter types, named as USD (Sdf) value types, plus ``prim`` (a relationship to a prim
#: on the shot stage, such as the model or the camera, hashed by its values at the frame).
PARAM_TYPES = {
    "bool", "int", "float", "double", "string", "token", "asset",
    "int2", "float2", "float3", "color3f", "float[]", "int[]", "string[]", "token[]",
    "prim",
}

#: File formats a wire can carry, with the extension of their cache entries.
FILE_KINDS = {"exr": ".exr", "usd": ".usda", "png": ".png", "json": ".json"}

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Param:
    """A parameter: an ``inputs:<name>`` attribute on the node prim (time samples allowed
    when ``animatable``)."""

    name: str
    type: str
    default: Any
    doc: str
    range: tuple[float | None, float | None] | None = None
    choices: tuple[str, ...] | None = None
    animatable: bool = True

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ValueError(f"parameter name {self.name!r} is not an identifier")
        if self.type not in PARAM_TYPES:
            raise ValueError(f"parameter {self.name!r}: unknown type {self.type!r}; one of {sorted(PARAM_TYPES)}")
        if self.type == "prim" and self.animatable:
            object.__setattr__(self, "animatable", False)


@dataclass(frozen=True)
class WireKind:
    """What a wire carries: a name saying what the file means (``chains``, ``markers``) and
    its file ``format`` (a key of :data:`FILE_KINDS`). Declared once (celtex's own in
    :mod:`celtex.nodes.kinds`) and named by the outputs that write it and the inputs that
    take it; kinds are equal by name and format."""

    name: str
    format: str
    doc: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ValueError(f"wire kind name {self.name!r} is not an identifier")
        if self.format not in FILE_KINDS:
            raise ValueError(f"wire kind {self.name!r}: unknown file format {self.format!r}; one of {sorted(FILE_KINDS)}")

    def __str__(self) -> str:
        return f"{self.name} ({self.format})"


@dataclass(frozen=True)
class Input:
    """A wire: an ``inputs:<name>`` attribute connected to an upstream ``outputs:*`` of one of
    the ``kinds`` it takes (one :class:`WireKind`, or a tuple of them)."""

    name: str
    kinds: WireKind | tuple[WireKind, ...]
    doc: str
    optional: bool = False
    multiple: bool = False  # several ordered connections (e.g. composite's layers)
    #: the node still runs when this wire's upstream fails: the input is then empty and
    #: ``ctx.failures[name]`` says why (the contact row of a frame whose warp failed)
    fallible: bool = False
    #: read at frame N + frame_offset (-1 the frame before, +1 the frame after); empty where
    #: that frame is outside the shot's range
    frame_offset: int = 0

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ValueError(f"input name {self.name!r} is not an identifier")
        if not isinstance(self.frame_offset, int) or isinstance(self.frame_offset, bool):
            raise ValueError(f"input {self.name!r}: frame_offset must be an int, got {self.frame_offset!r}")
        kinds = (self.kinds,) if isinstance(self.kinds, WireKind) else tuple(self.kinds)
        if not kinds or not all(isinstance(k, WireKind) for k in kinds):
            raise ValueError(f"input {self.name!r}: kinds must be one WireKind or a tuple of them, got {self.kinds!r}")
        object.__setattr__(self, "kinds", kinds)

    def takes(self, kind: WireKind) -> bool:
        return kind in self.kinds

    @property
    def kinds_text(self) -> str:
        return " or ".join(str(k) for k in self.kinds)

    @property
    def frame_text(self) -> str:
        """``"read at frame N-1"`` (``N+1``...) for an input read at another frame, else ``""``."""
        return f"read at frame N{self.frame_offset:+d}" if self.frame_offset else ""


@dataclass(frozen=True)
class Output:
    """A file the node writes, of one :class:`WireKind`: an ``outputs:<name>`` attribute
    others connect to."""

    name: str
    kind: WireKind
    doc: str

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ValueError(f"output name {self.name!r} is not an identifier")
        if not isinstance(self.kind, WireKind):
            raise ValueError(f"output {self.name!r}: kind must be a WireKind, got {self.kind!r}")

    @property
    def format(self) -> str:
        return self.kind.format

    @property
    def extension(self) -> str:
        return FILE_KINDS[self.kind.format]


@dataclass(frozen=True)
class Environment:
    """Something compute reads from outside the shot, such as the OCIO config ``$OCIO`` names:
    ``identity()`` is hashed into the key of every node that declares it, so a change there
    recomputes them (and only them)."""

    name: str
    identity: Callable[[], str]
    doc: str


class ComputeContext(Protocol):
    """What a node's ``compute`` sees (implemented by the engine)."""

    node_path: str
    frame: float | None              # None for a per-shot node
    frames: list[int]                # [frame]; a per-shot node's: the frames its inputs hold
    params: dict[str, Any]           # resolved at the frame; assets as absolute Paths
    inputs: dict[str, list[Path]]    # upstream files per wire, in connection order (per-shot: one a frame;
                                     # frame_offset: the neighbour's, [] where it is outside the shot)
    resolution: tuple[int, int]      # the shot's (width, height)
    failures: dict[str, list[str]]   # fallible inputs whose upstream failed: the failure messages

    def output(self, name: str) -> Path:
        """Where to write output ``name`` (a temporary file the engine commits)."""

    def stage(self):
        """The shot stage (``Usd.Stage``) masked to the prims the ``prim`` parameters name:
        nothing else is on it, since nothing else is in the key."""

    def warn(self, text: str, where: tuple[float, float] | None = None, subject: str | None = None) -> None:
        """Report something a user must act on (a stroke that found no ink, a fit relaxed at a
        kink): ``where`` a point (x, y) in image pixels, ``subject`` the stroke or marker name.
        Shown in the render summary with node and frame, kept in the cache manifest (a cached
        result shows it again) and listed by ``celtex messages``. The node still succeeds."""

    def note(self, text: str, where: tuple[float, float] | None = None, subject: str | None = None) -> None:
        """Report something worth knowing, shown like :meth:`warn` at the level ``note``."""

    def log(self, message: str) -> None:
        """The same as ``note(message)``."""


class NodeType:
    """Base of every node type. Subclasses fill in the declaration and ``compute``."""

    name: ClassVar[str]
    version: ClassVar[int] = 1
    doc: ClassVar[str] = ""
    inputs: ClassVar[tuple[Input, ...]] = ()
    params: ClassVar[tuple[Param, ...]] = ()
    outputs: ClassVar[tuple[Output, ...]] = ()
    environment: ClassVar[tuple[Environment, ...]] = ()
    frame_varying: ClassVar[bool] = False
    per_shot: ClassVar[bool] = False  # runs once per shot, after the frames its inputs come from

    def compute(self, ctx: ComputeContext) -> None:
        raise NotImplementedError

    @classmethod
    def validate(cls, stage, prim) -> list[str]:
        """Problems with what this node reads from the shot that its declaration cannot
        express, found at load before any compute (``stage`` is the composed shot, ``prim``
        the node prim, whose declared parameters have already been checked): one line each,
        naming the prim and attribute and what to author. The default finds none."""
        return []

    @classmethod
    def schema_name(cls) -> str:
        """The USD prim type of this node's codeless schema, e.g. ``CeltexUvRender``."""
        return "Celtex" + "".join(part.capitalize() for part in re.split(r"[_.\-]", cls.name))

    @classmethod
    def param(cls, name: str) -> Param:
        for p in cls.params:
            if p.name == name:
                return p
        raise KeyError(name)

    @classmethod
    def check_declaration(cls) -> None:
        """Raise ValueError when the declaration is inconsistent (duplicate names, bad defaults)."""
        names = [p.name for p in cls.params] + [i.name for i in cls.inputs]
        dupes = {n for n in names if names.count(n) > 1}
        if dupes:
            raise ValueError(f"node type {cls.name!r}: names declared twice: {sorted(dupes)}")
        outs = [o.name for o in cls.outputs]
        if len(set(outs)) != len(outs) or not outs:
            raise ValueError(f"node type {cls.name!r}: outputs must be non-empty and unique")
        if not isinstance(cls.version, int) or cls.version < 1:
            raise ValueError(f"node type {cls.name!r}: version must be a positive int")
        if cls.per_shot:
            why = ("it cannot also be frame_varying" if cls.frame_varying else
                   "its inputs take one connection each" if any(i.multiple for i in cls.inputs) else
                   "it runs at no frame: its inputs take no frame_offset" if any(i.frame_offset for i in cls.inputs) else
                   "its parameters hold for the shot: declare them animatable=False, and no prim"
                   if any(p.animatable or p.type == "prim" for p in cls.params) else "")
            if why:
                raise ValueError(f"node type {cls.name!r} runs once per shot: {why}")


def running(t: type[NodeType]) -> str:
    """``", frame-varying"``, ``", once per shot"`` or nothing: how often the type runs."""
    return ", once per shot" if t.per_shot else ", frame-varying" if t.frame_varying else ""


def describe(t: type[NodeType]) -> str:
    """Text for ``celtex nodes``: one node type with its whole interface."""
    out = [f"{t.name} (v{t.version}{running(t)}) — USD type {t.schema_name()}"]
    if t.doc:
        out.append("    " + t.doc.strip().splitlines()[0])
    for i in t.inputs:
        extra = (", optional" if i.optional else "") + (", several" if i.multiple else "") + \
            (f", {i.frame_text}" if i.frame_offset else "")
        out.append(f"  input  {i.name:<18} {i.kinds_text}{extra}: {i.doc}")
    for p in t.params:
        bits = [p.type, f"default {p.default!r}"]
        if p.range:
            bits.append(f"range [{p.range[0]}, {p.range[1]}]")
        if p.choices:
            bits.append("one of " + "|".join(p.choices))
        if not p.animatable:
            bits.append("not animatable")
        out.append(f"  param  {p.name:<18} {', '.join(bits)}: {p.doc}")
    for o in t.outputs:
        out.append(f"  output {o.name:<18} {o.kind}: {o.doc}")
    for e in t.environment:
        out.append(f"  reads  {e.name:<18} {e.doc}")
    return "\n".join(out)
