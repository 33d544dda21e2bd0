"""Errors that reach the user: each names the node, the frame and the file at fault."""

from __future__ import annotations


class BadInput(Exception):
    """Raised by a node's compute for bad input it read: say what and which file."""

    def __init__(self, message: str, *, file: str | None = None) -> None:
        super().__init__(message)
        self.file = file


class MissingExtra(Exception):
    """A feature needs an optional dependency that is not installed (a usage error, exit 2)."""

    def __init__(self, feature: str, extra: str, exc: ImportError) -> None:
        super().__init__(f"{feature} needs {exc.name or 'a package'} (not installed): pip install 'celtex[{extra}]'")


class NodeFailure(Exception):
    """A node failed at a frame (exit code 1). Carries everything the message needs."""

    def __init__(self, node: str, node_type: str, frame: float | None, cause: str, *, file: str | None = None) -> None:
        self.node, self.node_type, self.frame, self.cause, self.file = node, node_type, frame, cause, file
        where = f" reading {file}" if file else ""
        when = f"at frame {frame:g}" if frame is not None else "once for the shot"
        super().__init__(f"node {node} ({node_type}) failed {when}{where}: {cause}")

    def __reduce__(self):  # survives pickling across process pools and Dask workers
        return (_rebuild, (self.node, self.node_type, self.frame, self.cause, self.file))


class OutputFailure(Exception):
    """A terminal output could not be written where the shot says (exit code 1)."""

    def __init__(self, output: str, frame: float, path: str, cause: str) -> None:
        super().__init__(f"cannot write the output {output} of frame {frame:g} to {path}: {cause}")


def _rebuild(node, node_type, frame, cause, file):
    return NodeFailure(node, node_type, frame, cause, file=file)
