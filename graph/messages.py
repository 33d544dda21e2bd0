"""Messages a node reports while it computes: notes and warnings a user must see.

A node calls ``ctx.warn(text, where=(x, y), subject="outline")`` for something a user must
act on (a stroke that found no ink, a fit relaxed at a kink) and ``ctx.note(text, ...)`` (or
``ctx.log(text)``) for something worth knowing; ``where`` is a point in image pixels and
``subject`` the stroke or marker the message is about, both optional. The messages ride on
the task's :class:`~celtex.graph.evaluate.Outcome`, are written into the cache entry's
manifest (so a result found in the cache reports them again), are printed by the ``celtex
render`` summary with node, frame and place, and ``celtex messages`` lists them for a
finished render (DESIGN.md: "Warnings a user must act on ... are shown").
"""

from __future__ import annotations

from dataclasses import dataclass

NOTE, WARNING = "note", "warning"
LEVELS = (NOTE, WARNING)


@dataclass(frozen=True)
class Message:
    """One message: its level, its text, and optionally where (image pixels) and about what."""

    level: str
    text: str
    where: tuple[float, float] | None = None
    subject: str | None = None

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(f"message level must be one of {LEVELS}, got {self.level!r}")
        object.__setattr__(self, "text", str(self.text))
        if self.where is not None:
            x, y = (float(v) for v in self.where)
            object.__setattr__(self, "where", (x, y))
        if self.subject is not None:
            object.__setattr__(self, "subject", str(self.subject))

    def to_json(self) -> dict:
        return {"level": self.level, "text": self.text,
                "where": list(self.where) if self.where is not None else None, "subject": self.subject}

    @classmethod
    def from_json(cls, data: dict) -> Message:
        where = data.get("where")
        return cls(data.get("level", NOTE), data.get("text", ""), tuple(where) if where else None, data.get("subject"))


def manifest_messages(manifest: dict) -> list[Message]:
    """The messages a cache entry's manifest holds (none for entries written before messages)."""
    return [Message.from_json(m) for m in manifest.get("messages", [])]


def format_message(node: str, frame: float, message: Message) -> str:
    """One line: ``warning  /Graph/Trace  frame 3  'outline' at (120.5, 88.0): text``."""
    about = f"  {message.subject!r}" if message.subject else ""
    at = f" at ({message.where[0]:.1f}, {message.where[1]:.1f})" if message.where else ""
    return f"{message.level:<7}  {node}  frame {frame:g}{about}{at}: {message.text}"


def message_lines(outcomes) -> list[str]:
    """Every message of some outcomes (anything with ``node``, ``frame``, ``messages``), one
    line each, in frame order, warnings before notes within a frame."""
    rows = [(o.frame, m.level != WARNING, i, format_message(o.node, o.frame, m))
            for i, o in enumerate(outcomes) for m in o.messages]
    return [line for *_, line in sorted(rows)]
