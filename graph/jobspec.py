"""Job specs for farm managers: an Open Job Description job template, or an OpenCue job
spec built with pyoutline, for a shot.

DESIGN.md, "The engine contract": a single frame is one plain command, ``celtex frame SHOT N``,
for any farm manager. The template (specification ``jobtemplate-2023-09``, as AWS Deadline
Cloud and ``openjd run`` read it) has two steps. ``SharedStages`` renders the first frame (or
the first batch of frames), which also computes, once, every stage that does not vary in time;
``Frames``, which depends on it, has one task per remaining frame (``celtex frame``) or per
batch of ``batch`` frames (``celtex render --frames A-B`` in one process), so the farm's tasks
find the shared entries in the cache instead of all computing them at once. A node that reads
its neighbour frames (``Input.frame_offset``: motion vectors) needs frame N-1's and N+1's
upstream too: each task computes what it reads that the cache lacks (``make_plan`` plans it
with the frame), so no task waits on another; two tasks running at once may both compute a
neighbour's warp, and the write-once cache keeps one. The shot file, the
cache folder (both on storage every render node sees; a farm's path mapping rules apply to
them; defaults relative to the template's folder) and the ``celtex`` command are job parameters.
The OpenCue spec has the same two steps as two layers, the second depending on the first and
chunked ``batch`` frames a task.
"""

from __future__ import annotations

import json
import os
import shlex
from pathlib import Path

from .errors import MissingExtra
from .shot import Shot

SPECIFICATION = "jobtemplate-2023-09"


def frame_ranges(frames: list[int]) -> str:
    """Sorted frames as an Open Job Description range expression: ``[1, 2, 3, 7]`` -> ``"1-3,7"``."""
    runs: list[list[int]] = []
    for f in sorted(frames):
        if runs and f == runs[-1][1] + 1:
            runs[-1][1] = f
        else:
            runs.append([f, f])
    return ",".join(str(a) if a == b else f"{a}-{b}" for a, b in runs)


def _script(frames: str, batch: int | None) -> dict:
    """``celtex frame SHOT N`` for one frame, ``celtex render SHOT --frames A-B`` for a batch."""
    args = ["frame", "{{Param.ShotFile}}", frames] if batch is None else \
        ["render", "{{Param.ShotFile}}", "--frames", frames, "--no-sheets"]
    return {"actions": {"onRun": {"command": "{{Param.Celtex}}", "args": [*args, "--cache", "{{Param.CacheDir}}", "--quiet"]}}}


def openjd_template(shot: Shot, frames: list[int], folder: Path, *, batch: int | None = None) -> dict:
    """The job template for ``frames`` of ``shot``, as the dictionary its JSON or YAML encodes.

    Parameters
    ----------
    folder
        Where the template will lie: default paths are relative to it, as the specification
        has them (a job bundle moves with its shot).
    batch
        Frames per task (default: a task per frame).
    """
    frames = sorted(frames)
    size = batch or 1
    chunks = [frames[i:i + size] for i in range(0, len(frames), size)]
    first = chunks[0]
    steps = [{
        "name": "SharedStages",
        "description": f"frames {frame_ranges(first)}, and once every stage that does not vary in time",
        "script": _script(frame_ranges(first), batch),
    }]
    if len(chunks) > 1:
        param = ({"name": "Frame", "type": "INT", "range": frame_ranges(frames[len(first):])} if batch is None else
                 {"name": "Frames", "type": "STRING", "range": [frame_ranges(c) for c in chunks[1:]]})
        steps.append({
            "name": "Frames",
            "description": "the other frames" + (f", {batch} a task" if batch else ", one a task"),
            "dependencies": [{"dependsOn": "SharedStages"}],
            "parameterSpace": {"taskParameterDefinitions": [param]},
            "script": _script("{{Task.Param." + param["name"] + "}}", batch),
        })
    return {
        "specificationVersion": SPECIFICATION,
        "name": f"celtex {shot.path.parent.name}/{shot.path.name} frames {frame_ranges(frames)}",
        "description": "Texture mapping for cel animation: renders the shot's frames into its cache and outputs.",
        "parameterDefinitions": [
            {"name": "ShotFile", "type": "PATH", "objectType": "FILE", "dataFlow": "IN",
             "description": "the shot layer, on storage every render node sees", "default": os.path.relpath(shot.path, folder)},
            {"name": "CacheDir", "type": "PATH", "objectType": "DIRECTORY", "dataFlow": "INOUT",
             "description": "the shared write-once cache", "default": os.path.relpath(Path(shot.cache_dir).resolve(), folder)},
            {"name": "Celtex", "type": "STRING", "description": "the celtex command on the render nodes",
             "default": "celtex"},
        ],
        "steps": steps,
    }


def write_openjd(shot: Shot, frames: list[int], out: Path | None, *, batch: int | None = None) -> str:
    """The template as JSON text, also written to ``out`` when given (else it is for the current folder)."""
    folder = (out.parent if out is not None else Path.cwd()).resolve()
    text = json.dumps(openjd_template(shot, frames, folder, batch=batch), indent=2) + "\n"
    if out is not None:
        out.write_text(text)
    return text


def opencue_spec(shot: Shot, frames: list[int], *, batch: int | None = None, show: str | None = None,
                 celtex: str = "celtex") -> str:
    """The OpenCue job spec (XML, as ``pycue``'s ``launchSpec`` and ``cuerun`` submit it) built
    with pyoutline: a ``shared`` layer rendering the first frame or batch, then a ``frames``
    layer depending on it, chunked ``batch`` frames a task (OpenCue's ``#FRAME_START#`` and
    ``#FRAME_END#`` tokens bound each chunk, so batches need a contiguous frame range).

    Parameters
    ----------
    show
        The OpenCue show (default: pyoutline's configured ``default_show``).
    celtex
        The celtex command on the render nodes.
    """
    try:
        from outline import Outline, cuerun
        from outline.backend import cue
        from outline.modules.shell import Shell
    except ImportError as exc:
        raise MissingExtra("an OpenCue job spec", "farm", exc) from None

    frames = sorted(frames)
    if batch is not None and frames != list(range(frames[0], frames[-1] + 1)):
        raise ValueError(f"OpenCue chunks are frame intervals: --batch needs a contiguous range, not {frame_ranges(frames)}")
    size = batch or 1
    base = [*shlex.split(celtex), "render" if batch else "frame", str(shot.path)]
    frame_args = ["--frames", "#FRAME_START#-#FRAME_END#", "--no-sheets"] if batch else ["#IFRAME#"]
    command = shlex.join([*base, *frame_args, "--cache", str(Path(shot.cache_dir).resolve()), "--quiet"])
    job = Outline(f"celtex_{shot.path.parent.name}", shot=shot.path.parent.name, show=show)
    shared = Shell("shared", command=command, range=frame_ranges(frames[:size]), chunk=size)
    job.add_layer(shared)
    if len(frames) > size:
        rest = Shell("frames", command=command, range=frame_ranges(frames[size:]), chunk=size)
        rest.depend_all(shared)
        job.add_layer(rest)
    job.set_frame_range(frame_ranges(frames))
    return cue.serialize_simple(cuerun.OutlineLauncher(job))
