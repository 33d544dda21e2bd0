"""The node model: a node type declares its interface once, and everything derives from it.

A node type is a class deriving from :class:`NodeType` that declares, as class attributes,
its wired ``inputs`` (:class:`Input`), its ``params`` (:class:`Param`), its ``outputs``
(:class:`Output`), whether it is ``frame_varying``, and a ``version``. From that single
declaration celtex derives the USD codeless schema (``celtex schema``), the validation of
a shot's parameters, the ``celtex nodes`` listing, and the cache key (Gaffer's habit: the
hash appends exactly what compute reads, so dependencies can never go stale).

``compute(ctx)`` receives a :class:`ComputeContext`: resolved parameter values, the paths
of the upstream files on its wires, and a path to write each output to; it reports what a
user must see with ``ctx.warn(text, where=(x, y), subject="outline")`` or ``ctx.note(...)``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

#: Parameter types, named as USD (Sdf) value types, plus ``prim`` (a relationship to a prim
#: on the shot stage, such as the model or the camera, hashed by its values at the frame).
PARAM_TYPES = {
    "bool", "int", "float", "double", "string", "token", "asset",
    "int2", "float2", "float3", "color3f", "float[]", "int[]", "string[]", "token[]",
    "prim",
}

#: File kinds a node can emit or take on a wire, with the extension of their cache entries.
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
class Input:
    """A wire: an ``inputs:<name>`` attribute connected to an upstream ``outputs:*``."""

    name: str
    kind: str
    doc: str
    optional: bool = False
    multiple: bool = False  # several ordered connections (e.g. composite's layers)
    #: the node still runs when this wire's upstream fails: the input is then empty and
    #: ``ctx.failures[name]`` says why (the contact row of a frame whose warp failed)
    fallible: bool = False

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ValueError(f"input name {self.name!r} is not an identifier")
        if self.kind not in FILE_KINDS:
            raise ValueError(f"input {self.name!r}: unknown file kind {self.kind!r}; one of {sorted(FILE_KINDS)}")


@dataclass(frozen=True)
class Output:
    """A file the node writes: an ``outputs:<name>`` attribute others connect to."""

    name: str
    kind: str
    doc: str

    def __post_init__(self) -> None:
        if not _NAME.match(self.name):
            raise ValueError(f"output name {self.name!r} is not an identifier")
        if self.kind not in FILE_KINDS:
            raise ValueError(f"output {self.name!r}: unknown file kind {self.kind!r}; one of {sorted(FILE_KINDS)}")

    @property
    def extension(self) -> str:
        return FILE_KINDS[self.kind]


class ComputeContext(Protocol):
    """What a node's ``compute`` sees (implemented by the engine)."""

    node_path: str
    frame: float
    params: dict[str, Any]           # resolved at the frame; assets as absolute Paths
    inputs: dict[str, list[Path]]    # upstream files per wire, in connection order
    resolution: tuple[int, int]      # the shot's (width, height)
    failures: dict[str, list[str]]   # fallible inputs whose upstream failed: the failure messages

    def output(self, name: str) -> Path:
        """Where to write output ``name`` (a temporary file the engine commits)."""

    def stage(self):
        """The composed shot stage (``Usd.Stage``), for ``prim`` parameters."""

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
    frame_varying: ClassVar[bool] = False

    def compute(self, ctx: ComputeContext) -> None:
        raise NotImplementedError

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


def describe(t: type[NodeType]) -> str:
    """Text for ``celtex nodes``: one node type with its whole interface."""
    out = [f"{t.name} (v{t.version}{', frame-varying' if t.frame_varying else ''}) — USD type {t.schema_name()}"]
    if t.doc:
        out.append("    " + t.doc.strip().splitlines()[0])
    for i in t.inputs:
        extra = (", optional" if i.optional else "") + (", several" if i.multiple else "")
        out.append(f"  input  {i.name:<18} {i.kind}{extra}: {i.doc}")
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
    return "\n".join(out)
