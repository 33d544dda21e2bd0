"""Where a render may write: outputs stay under the output root and off the shot's inputs.

DESIGN.md, "The artist's work is sacred". Every ``CeltexOutput`` ``path`` is
relative to the output root (``--out DIR``, default the shot's folder). Before anything is
computed, :func:`check_outputs` refuses (as an invalid shot, exit 2) an output path that is

- absolute, or leaves the output root (``../``) — judged on the path as written, so a
  folder the user symlinked elsewhere (``render -> /big/disk``) is still theirs to use;
- the same file as an input of the shot, or a folder holding one: any layer of the USD
  layer stack, any file a node's ``asset`` parameter names (the drawings, the texture, the
  plate), at any time sample;
- inside the cache folder, or the same file as another output.

The cache folder may be anywhere (``CeltexShot.cacheDir``, ``$CELTEX_CACHE`` or
``--cache``) except where it would hold an input: ``celtex cache gc`` owns everything below
it, so no input may be the cache folder or lie anywhere below it. Inside an input's folder
is fine (``art/cache`` holds no drawing).

Frame-numbered patterns are compared by every file they can name, not by the frames of one
run: ``render/####.png`` lands on ``render/0003.png`` and on the drawings ``render/####.png``
alike. Inputs and outputs are compared after resolving symbolic links.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

from .frames import split_frame_pattern
from .shot import Shot, ShotError, authoring_layer_dir, to_python

#: In a compiled pattern: a frame number (an optional minus sign, then digits).
_FRAME = None
#: In a compiled pattern: anything at all, for "a file below this folder".
_BELOW = ...


def check_outputs(shot: Shot, out_dir: str | os.PathLike | None = None) -> None:
    """Raise :class:`ShotError` naming every output (prim, attribute, path) that would
    leave the output root or land on an input, the cache or another output, and a cache
    folder that holds an input."""
    root = shot.output_root(out_dir)
    cache = os.path.realpath(shot.cache_dir)
    inputs = list(shot_inputs(shot))
    problems: list[str] = []
    written: list[tuple[str, str]] = []
    for where, raw in output_targets(shot):
        rel = os.path.normpath(raw)
        if os.path.isabs(raw):
            problems.append(f"{where} @{raw}@ is an absolute path; output paths are relative to the "
                            f"output root ({root}: --out, default the shot's folder)")
            continue
        if rel == os.curdir or rel == os.pardir or rel.startswith(os.pardir + os.sep):
            problems.append(f"{where} @{raw}@ leaves the output root {root}")
            continue
        target = os.path.realpath(root / rel)
        landing = [f"would overwrite an input of the shot, {what} ({path})" for what, path in inputs
                   if can_coincide(target, path)]
        landing += [f"would replace the folder of an input of the shot, {what} ({path})" for what, path in inputs
                    if can_coincide(target + os.sep, path, below=True)]
        if can_coincide(target, cache) or any(can_coincide(a + os.sep, b, below=True)
                                              for a, b in ((cache, target), (target, cache))):
            landing.append(f"would land in the cache folder {cache}")
        landing += [f"would overwrite the output {other} ({path})" for other, path in written
                    if can_coincide(target, path)]
        problems += [f"{where} @{raw}@ {what}" for what in landing]
        written.append((where, target))
    holding = [f"{what} ({path})" for what, path in inputs
               if can_coincide(cache, path) or can_coincide(cache + os.sep, path, below=True)]
    if holding:
        more = f" and {len(holding) - 3} more" if len(holding) > 3 else ""
        problems.append(f"the cache folder {cache} ({cache_source(shot)}) holds inputs of the shot: "
                        f"{'; '.join(holding[:3])}{more}; `celtex cache gc` owns everything below it, so "
                        f"choose a folder with no input inside")
    if problems:
        raise ShotError(f"invalid shot {shot.path}:\n  " + "\n  ".join(problems))


def output_targets(shot: Shot) -> Iterator[tuple[str, str]]:
    """(``</Shot/Name>.path``, the path as written) for every output."""
    for out in shot.outputs:
        yield f"{out.prim}.path", out.path


def shot_inputs(shot: Shot) -> Iterator[tuple[str, str]]:
    """(what, resolved path pattern) for every file the shot reads: each layer it composes,
    and each ``asset`` parameter of each node, as authored (default and every time sample)."""
    from pxr import Usd

    for layer in shot.stage.GetUsedLayers():
        if layer.realPath:
            yield "a layer of its stack", os.path.realpath(layer.realPath)
    for node in shot.nodes.values():
        for p in (p for p in node.type.params if p.type == "asset"):
            where = f"{node.path}.inputs:{p.name}"
            attr = node.prim.GetAttribute(f"inputs:{p.name}")
            if not attr or not attr.HasAuthoredValue():
                if p.default:
                    yield where, os.path.realpath(os.path.join(shot.path.parent, p.default))
                continue
            for time in [Usd.TimeCode.Default(), *map(Usd.TimeCode, attr.GetTimeSamples())]:
                value = to_python(attr.Get(time))
                if value:
                    yield where, os.path.realpath(os.path.join(authoring_layer_dir(attr, time), value))


def cache_source(shot: Shot) -> str:
    """Which setting chose the shot's cache folder (``--cache`` wins, then ``$CELTEX_CACHE``,
    then ``CeltexShot.cacheDir``, then ``.celtex/cache`` beside the shot)."""
    cache = os.path.realpath(shot.cache_dir)
    authored = next((to_python(a.Get()) for p in shot.stage.Traverse() if p.GetTypeName() == "CeltexShot"
                     and (a := p.GetAttribute("cacheDir")) and a.HasAuthoredValue()), None)
    for source, path in (("$CELTEX_CACHE", os.environ.get("CELTEX_CACHE")),
                         ("CeltexShot.cacheDir", authored and os.path.join(shot.path.parent, authored)),
                         ("the default, beside the shot", shot.path.parent / ".celtex" / "cache")):
        if path and os.path.realpath(path) == cache:
            return f"from {source}"
    return "from --cache"


# -- can two patterns name one file? ------------------------------------------------------------

def can_coincide(a: str, b: str, *, below: bool = False) -> bool:
    """Whether the frame-numbered path patterns ``a`` and ``b`` can name the same path, each at
    any frame; with ``below``, whether ``b`` can name a path that starts with ``a`` (a file
    below the folder ``a`` when ``a`` ends with a separator).

    A frame number is an optional minus sign and digits, whatever the padding: a little wider
    than what :func:`~celtex.graph.frames.frame_path` writes, so a collision is never missed.
    Decided by walking both patterns' automata in step over the characters they can read.
    """
    pa = _compile(a) + ([_BELOW] if below else [])
    pb = _compile(b)
    if _FRAME not in pa and _BELOW not in pa and _FRAME not in pb:
        return a == b
    literal = [_literal_run(pa), _literal_run(pb)]  # the folders before any frame number must agree,
    if not (literal[0].startswith(literal[1]) or literal[1].startswith(literal[0])):
        return False
    ends = [_literal_run(pa[::-1]), _literal_run(pb[::-1])]  # and so must the ends (the extensions)
    if not (ends[0].startswith(ends[1]) or ends[1].startswith(ends[0])):
        return False
    cut = min(map(len, literal))  # the common start says nothing more: walk from there
    pa, pb = pa[cut:], pb[cut:]
    alphabet = {c for t in pa + pb if isinstance(t, str) for c in t} | set("0123456789-")
    start = (_closure(pa, {(0, 0)}), _closure(pb, {(0, 0)}))
    seen, todo = {start}, [start]
    while todo:
        sa, sb = todo.pop()
        if (len(pa), 0) in sa and (len(pb), 0) in sb:
            return True
        for c in alphabet:
            step = (_step(pa, sa, c), _step(pb, sb, c))
            if step[0] and step[1] and step not in seen:
                seen.add(step)
                todo.append(step)
    return False


def _literal_run(tokens: list) -> str:
    """The characters before the first frame number (or :data:`_BELOW`)."""
    run = []
    for t in tokens:
        if t is _FRAME or t is _BELOW:
            break
        run.append(t)
    return "".join(run)


def _compile(pattern: str) -> list:
    """A pattern as a list of single characters and :data:`_FRAME` tokens."""
    return [t for piece in split_frame_pattern(pattern) for t in (piece if piece is not None else [_FRAME])]


def _closure(tokens: list, states: set) -> frozenset:
    """``states`` (token index, 0 = at its start / 1 = read a minus / 2 = read digits) with every
    state reachable without reading: past a frame number that has digits, past :data:`_BELOW`."""
    states, todo = set(states), list(states)
    while todo:
        i, sub = todo.pop()
        if i < len(tokens) and (tokens[i] is _BELOW or (tokens[i] is _FRAME and sub == 2)) and (i + 1, 0) not in states:
            states.add((i + 1, 0))
            todo.append((i + 1, 0))
    return frozenset(states)


def _step(tokens: list, states: frozenset, c: str) -> frozenset:
    after = set()
    for i, sub in states:
        if i == len(tokens):
            continue
        t = tokens[i]
        if t is _BELOW:
            after.add((i, 0))
        elif t is _FRAME:
            if c.isdigit():
                after.add((i, 2))
            elif c == "-" and sub == 0:
                after.add((i, 1))
        elif t == c:
            after.add((i + 1, 0))
    return _closure(tokens, after)
