"""The ``celtex`` command.

Exit codes: 0 success; 1 a node failed (the message names node, frame, file and cause);
2 bad usage or an invalid shot.

Packages add subcommands through the entry-point group ``celtex.commands``: each entry is a
callable receiving argparse's subparsers, which adds its commands (calling
:func:`add_shot_arguments` for the usual ``SHOT`` and ``--cache``) and sets ``func`` to a
function of the parsed arguments returning the exit code. celtex.nodes adds ``celtex
markers`` so; the engine never imports a node package itself (DESIGN.md).
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import entry_points
from pathlib import Path

from .cache import Cache
from .declare import describe, running
from .errors import MissingExtra, NodeFailure
from .frames import FrameSpecError, select_frames
from .registry import PluginError, registry
from .shot import ShotError, load_shot

EXIT_OK, EXIT_NODE_FAILED, EXIT_USAGE = 0, 1, 2
COMMANDS_GROUP = "celtex.commands"


def add_shot_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The arguments every shot command takes: the shot layer and ``--cache``."""
    parser.add_argument("shot", help="the shot layer (shot.usda)")
    parser.add_argument("--cache", help="cache folder (the first set of: this, $CELTEX_CACHE, the shot's cacheDir, "
                                        ".celtex/cache beside the shot)")
    return parser


def _shot_and_cache(args, shot=None):
    """The shot (loaded unless given) and its cache, its outputs checked first: an invalid
    shot leaves no trace, not even an empty cache folder."""
    from .containment import check_outputs

    shot = shot or load_shot(args.shot, cache_dir=args.cache)
    check_outputs(shot, getattr(args, "out", None))  # before the cache folder is made: an invalid shot leaves no trace
    return shot, Cache(shot.cache_dir)


def cmd_render(args) -> int:
    from .execute import render

    if (args.batch is not None or args.retries) and args.scheduler is None:
        print("celtex: --batch and --retries go with --scheduler", file=sys.stderr)
        return EXIT_USAGE
    shot = load_shot(args.shot, cache_dir=args.cache)
    frames = select_frames(args.frames, shot.frames[0], shot.frames[-1])
    shot, cache = _shot_and_cache(args, shot)
    try:
        report = render(shot, frames, cache, workers=args.workers, out_dir=args.out,
                        progress=not args.quiet, explain=print if args.explain else None,
                        scheduler=args.scheduler, batch=args.batch, retries=args.retries,
                        sheets=not args.no_sheets)
    except OSError as exc:
        if args.scheduler is None:
            raise
        print(f"celtex: cannot reach the Dask scheduler at {args.scheduler}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"celtex: {len(frames)} frames of {shot.path.name} in {report.seconds:.1f} s; cache {cache.root}")
    for node, counts in report.counts().items():
        bits = ", ".join(f"{counts[s]} {s}" for s in ("computed", "cached", "failed", "skipped") if counts[s])
        print(f"  {node:<32} {bits}")
    if report.written or report.kept:
        print(f"  outputs: {len(report.written)} written, {len(report.kept)} already up to date, "
              f"e.g. {(report.written or report.kept)[-1]}")
    for path in report.shot_outputs:
        print(f"  once per shot: {path}")
    for note in shot.upgrades:
        print(f"  note: {note}")
    print_messages(report.outcomes.values(), indent="  ")
    for failure in report.failures:
        print(f"celtex: error: {failure}", file=sys.stderr)
    return EXIT_NODE_FAILED if report.failures else EXIT_OK


def print_messages(outcomes, *, indent: str = "") -> int:
    """Print the nodes' notes and warnings of some outcomes, one line each; how many."""
    from .messages import WARNING, message_lines

    outcomes = list(outcomes)
    lines = message_lines(outcomes)
    if lines:
        warnings = sum(m.level == WARNING for o in outcomes for m in o.messages)
        print(f"{indent}messages: {warnings} warning{'s' * (warnings != 1)}, {len(lines) - warnings} "
              f"note{'s' * (len(lines) - warnings != 1)}")
        for line in lines:
            print(f"{indent}  {line}")
    return len(lines)


def cmd_messages(args) -> int:
    from .evaluate import cached_outcome, make_plan

    shot, cache = _shot_and_cache(args)
    frames = select_frames(args.frames, shot.frames[0], shot.frames[-1])
    plan = make_plan(shot, frames, cache)
    found, missing = [], 0
    for task in plan.tasks.values():
        entry = cache.lookup(task.node_type, task.key)
        if entry is None:
            missing += 1
        else:
            found.append(cached_outcome(task, entry))
    if not print_messages(found):
        print("no messages")
    if missing:
        print(f"celtex: {missing} of {len(plan.tasks)} tasks of these frames are not in the cache "
              f"(not rendered yet, or failed): `celtex render` them first", file=sys.stderr)
    for failure in plan.failures:
        print(f"celtex: error: {failure}", file=sys.stderr)
    return EXIT_NODE_FAILED if plan.failures else EXIT_OK


def cmd_frame(args) -> int:
    args.frames = str(args.frame)
    args.no_sheets = True  # farm tasks run frames at once: per-shot nodes are for `render` and `contact-sheet`
    return cmd_render(args)


def cmd_graph(args) -> int:
    shot = load_shot(args.shot, cache_dir=args.cache)
    if args.dot:
        print("digraph celtex {\n  rankdir=LR;\n  node [shape=box, fontname=Helvetica];")
        for path, node in shot.nodes.items():
            varying = shot.time_varying_params(node)
            label = f"{path.rsplit('/', 1)[-1]}\\n({node.type.name})" + (f"\\nanimated: {', '.join(varying)}" if varying else "")
            print(f'  "{path}" [label="{label}"];')
            offsets = {i.name: i.frame_text for i in node.type.inputs}
            for name, wires in node.wires.items():
                for w in wires:
                    at = f" ({offsets[name]})" if offsets[name] else ""
                    print(f'  "{w.node}" -> "{path}" [label="{w.output} → {name}{at}"];')
        print("}")
        return EXIT_OK
    print(f"shot {shot.path}  frames {shot.frames[0]}-{shot.frames[-1]}  resolution {shot.resolution[0]}x{shot.resolution[1]}")
    for note in shot.upgrades:
        print(f"note: {note}")
    for path, node in shot.nodes.items():
        print(f"{path}  ({node.type.name} v{node.type.version}{running(node.type)})")
        offsets = {i.name: i.frame_text for i in node.type.inputs}
        for name, wires in node.wires.items():
            for w in wires:
                print(f"    inputs:{name} <- {w.node}.outputs:{w.output}" + (f"  ({offsets[name]})" if offsets[name] else ""))
        varying = shot.time_varying_params(node)
        if varying:
            print(f"    varies in time: {', '.join('inputs:' + v for v in varying)}")
    for out in shot.outputs:
        print(f"output {out.name}: {out.node}.outputs:{out.output} -> {out.path}")
    return EXIT_OK


def cmd_nodes(args) -> int:
    reg = registry()
    for t in reg.types():
        print(describe(t))
        print(f"  from {reg.origin(t.name)}\n")
    if not reg.names():
        print("no node types registered")
    return EXIT_OK


def cmd_schema(args) -> int:
    from celtex.schemas import SCHEMA_DIR

    from .schema import builtin_node_types, generate, update_contracts

    usda, plug = generate(builtin_node_types())
    out = Path(args.out)
    targets = {out / "generatedSchema.usda": usda, out / "plugInfo.json": plug}
    prose = out / "files" if (out / "files").is_dir() else SCHEMA_DIR / "files"  # the hand-written parts
    try:
        contracts = update_contracts({p.name: p.read_text() for p in sorted(prose.glob("*.md"))}, builtin_node_types())
    except ValueError as exc:
        print(f"celtex: {exc}", file=sys.stderr)
        return EXIT_USAGE
    targets.update({out / "files" / name: text for name, text in contracts.items()})
    if args.check:
        stale = [str(p) for p, text in targets.items() if not p.exists() or p.read_text() != text]
        if stale:
            print(f"celtex: schema out of date: {', '.join(stale)}; run `celtex schema`", file=sys.stderr)
            return EXIT_NODE_FAILED
        print("schema up to date")
        return EXIT_OK
    written = 0
    for path, text in targets.items():
        if not path.exists() or path.read_text() != text:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f"wrote {path}")
            written += 1
    if not written:
        print("schema up to date")
    return EXIT_OK


def _chosen_cache(args, shot) -> tuple[Path, str]:
    """The cache ``celtex cache`` looks at, and which setting chose it: ``--cache``, then
    ``$CELTEX_CACHE``, then the shot's (as ``render`` finds it), then ./.celtex/cache."""
    if args.cache:
        return Path(args.cache).resolve(), "--cache"
    if os.environ.get("CELTEX_CACHE"):
        return Path(os.environ["CELTEX_CACHE"]).resolve(), "$CELTEX_CACHE"
    if shot is not None:
        return shot.cache_dir.resolve(), f"the cache of {args.shot}"
    return Path(".celtex/cache").resolve(), "the default: .celtex/cache in the current folder"


def cmd_cache(args) -> int:
    shot = load_shot(args.shot) if args.shot else None
    root, source = _chosen_cache(args, shot)
    if args.action == "gc" and shot is not None:
        from .deliver import old_temporaries

        old = old_temporaries(shot)
        for path in old:
            path.unlink(missing_ok=True)
        if old:
            print(f"removed {len(old)} hidden links an older celtex left beside the outputs of {args.shot}")
    if not root.is_dir():
        print(f"celtex: no cache at {root} ({source}); name one with a shot, --cache DIR or $CELTEX_CACHE",
              file=sys.stderr)
        return EXIT_USAGE
    cache = Cache(root, create=False)
    if args.action == "info":
        stats = cache.info()
        print(f"cache {cache.root}")
        for node_type, s in stats.items():
            print(f"  {node_type:<20} {s['entries']:>6} entries  {s['bytes'] / 1e6:>9.1f} MB")
        total = sum(s["bytes"] for s in stats.values())
        print(f"  {'total':<20} {sum(s['entries'] for s in stats.values()):>6} entries  {total / 1e6:>9.1f} MB")
    else:
        removed = cache.gc(older_than_days=args.older_than)
        print(f"cache {cache.root}: removed " + ", ".join(f"{n} {k}" for k, n in removed.items()))
    return EXIT_OK


def cmd_new(args) -> int:
    from .new_shot import new_shot

    resolution = None
    if args.resolution:
        try:
            resolution = tuple(int(v) for v in args.resolution.lower().split("x"))
        except ValueError:
            resolution = ()
        if len(resolution) != 2:
            print(f"celtex: --resolution takes WxH, e.g. 1920x1080, not {args.resolution!r}", file=sys.stderr)
            return EXIT_USAGE
    shot = new_shot(Path(args.shot_dir), model=Path(args.model), camera=Path(args.camera), art=args.art,
                    texture=Path(args.texture), frames=args.frames, plate=Path(args.plate) if args.plate else None,
                    resolution=resolution, model_prim=args.model_prim, camera_prim=args.camera_prim)
    print(f"celtex: new shot {shot}\n  add the strokes and marker pairs to {shot.parent / 'markers.usda'}, "
          f"then: celtex render {shot}")
    return EXIT_OK


def cmd_jobspec(args) -> int:
    from .jobspec import opencue_spec, write_openjd

    shot = load_shot(args.shot, cache_dir=args.cache)
    frames = select_frames(args.frames, shot.frames[0], shot.frames[-1])
    if args.format == "openjd":
        text = write_openjd(shot, frames, args.output, batch=args.batch)
        how = f"run it with `openjd run {args.output}`, or submit it to a farm that reads Open Job Description"
    else:
        try:
            text = opencue_spec(shot, frames, batch=args.batch, show=args.show) + "\n"
        except ValueError as exc:
            print(f"celtex: {exc}", file=sys.stderr)
            return EXIT_USAGE
        how = "submit it with pycue's opencue.api.launchSpec"
        if args.output is not None:
            args.output.write_text(text)
    if args.output is None:
        print(text, end="")
    else:
        print(f"wrote {args.output}: {how}")
    return EXIT_OK


def cmd_upgrade(args) -> int:
    from .upgrade import write_upgrades

    shot = load_shot(args.shot)
    for note in shot.upgrades:
        print(f"{note.node} ({note.type_name}) v{note.from_version} -> v{note.to_version}")
    written = write_upgrades(shot)
    for layer, backup in written:
        print(f"wrote {layer} (the layer as it was: {backup})")
    if not written:
        print(f"{shot.path} is up to date: every node is written for this celtex's node type versions")
    return EXIT_OK


def cmd_contact_sheet(args) -> int:
    from .execute import render

    shot, cache = _shot_and_cache(args)
    report = render(shot, [], cache, out_dir=args.out, progress=False)
    for path in report.shot_outputs:
        print(f"contact sheet: {path}")
    if not report.shot_outputs:
        print(f"celtex: nothing to stack: no frame of {shot.path.name} is in the cache {cache.root} "
              "(or the shot has no node that runs once per shot)")
    for failure in report.failures:
        print(f"celtex: error: {failure}", file=sys.stderr)
    return EXIT_NODE_FAILED if report.failures else EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="celtex", description="Texture mapping for cel animation, as a cached node graph.")
    parser.add_argument("--version", action="version", version=f"celtex {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    def shot_command(name, help_text):
        return add_shot_arguments(sub.add_parser(name, help=help_text))

    for name, help_text in (("render", "render frames of a shot"), ("frame", "render one frame in this process")):
        p = shot_command(name, help_text)
        if name == "render":
            p.add_argument("--frames", help="frames to render, e.g. 1-23,30-40x2 (default: the shot's range)")
            p.add_argument("--workers", type=_positive, help="local worker processes (default 1; with --scheduler dask, one per core)")
            p.add_argument("--scheduler", metavar="dask|tcp://HOST:PORT",
                           help="run on Dask distributed: a local cluster (dask) or an existing scheduler's address")
            p.add_argument("--batch", type=_positive, metavar="N", help="with --scheduler: N frames per Dask task (default: one task per node and frame)")
            p.add_argument("--retries", type=_not_negative, default=0, metavar="N",
                           help="with --scheduler: run a task lost with a dying worker (or that raised) again up to N times")
            p.add_argument("--no-sheets", action="store_true",
                           help="do not run the nodes that run once per shot, the contact sheet (farm batches; "
                                "`celtex contact-sheet` runs them after)")
        else:
            p.add_argument("frame", type=int)
            p.set_defaults(workers=1, scheduler=None, batch=None, retries=0)
        p.add_argument("--explain", action="store_true", help="say for every node and frame whether it was computed or found, and why")
        p.add_argument("--out", type=Path, help="write terminal outputs under this folder instead of beside the shot")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
        p.set_defaults(func=cmd_render if name == "render" else cmd_frame)
    p = shot_command("jobspec", "write a job template for a farm manager: a task per frame or batch, running celtex frame")
    p.add_argument("--format", choices=["openjd", "opencue"], default="openjd",
                   help="openjd: an Open Job Description template (jobtemplate-2023-09, JSON); opencue: an OpenCue job spec (XML)")
    p.add_argument("--show", help="opencue: the show (default: pyoutline's default_show)")
    p.add_argument("--frames", help="frames to render (default: the shot's range)")
    p.add_argument("--batch", type=_positive, metavar="N", help="N frames per task (default: one task per frame)")
    p.add_argument("-o", "--output", type=Path, help="file to write (default: standard output)")
    p.set_defaults(func=cmd_jobspec)
    p = shot_command("graph", "print the shot's node graph")
    p.add_argument("--dot", action="store_true", help="write Graphviz text")
    p.set_defaults(func=cmd_graph)
    p = sub.add_parser("upgrade", help="write the upgrades of nodes written for older node type versions into the "
                                       "shot's layers (each layer it changes is kept as LAYER.bak)")
    p.add_argument("shot", help="the shot layer (shot.usda)")
    p.set_defaults(func=cmd_upgrade)
    p = shot_command("messages", "list the nodes' warnings and notes of rendered frames again, from the cache")
    p.add_argument("--frames", help="frames to list, e.g. 1-23,30-40x2 (default: the shot's range)")
    p.set_defaults(func=cmd_messages)
    p = shot_command("contact-sheet", "run the nodes that run once per shot (the contact sheet) over the frames in the cache")
    p.add_argument("--out", type=Path, help="write their outputs under this folder instead of beside the shot (as render --out)")
    p.set_defaults(func=cmd_contact_sheet)
    p = sub.add_parser("new", help="start a new shot from celtex's standard graph layer")
    p.add_argument("shot_dir", help="the folder to create the shot in")
    p.add_argument("--model", required=True, help="USD layer with the textured model (a UsdGeom.Mesh with primvars:st)")
    p.add_argument("--camera", required=True, help="USD layer with the shot camera (a UsdGeom.Camera)")
    p.add_argument("--art", required=True, help="the scanned drawings, frame-numbered: 'art/####.png'")
    p.add_argument("--texture", required=True, help="the model's texture image")
    p.add_argument("--frames", required=True, help="the frame range, e.g. 1-24")
    p.add_argument("--plate", help="background plate image")
    p.add_argument("--resolution", help="WxH (default: the size of the first drawing)")
    p.add_argument("--model-prim", help="the mesh prim (default: the first Mesh in the model layer)")
    p.add_argument("--camera-prim", help="the camera prim (default: the first Camera in the camera layer)")
    p.set_defaults(func=cmd_new)
    sub.add_parser("nodes", help="list every node type with its parameters").set_defaults(func=cmd_nodes)
    p = sub.add_parser("schema", help="generate the USD codeless schema and the file contracts' tables "
                       "(schemas/files/*.md) from the node declarations")
    from celtex.schemas import SCHEMA_DIR
    p.add_argument("--out", default=str(SCHEMA_DIR), help="folder to write (default: the installed schemas/)")
    p.add_argument("--check", action="store_true", help="only check the files are up to date")
    p.set_defaults(func=cmd_schema)
    p = sub.add_parser("cache", help="inspect or clean a cache",
                       description="info: entries and size per node type. gc: remove the debris no running "
                                   "celtex holds (temporaries of killed renders, in the cache and beside "
                                   "outputs; entry files without a manifest; the quarantine; with a shot, the hidden "
                                   "links older celtex versions left beside its outputs).")
    p.add_argument("action", choices=["info", "gc"])
    p.add_argument("shot", nargs="?", help="a shot layer: look at the cache its renders use")
    p.add_argument("--cache", help="cache folder (default: $CELTEX_CACHE, else the shot's, else ./.celtex/cache)")
    p.add_argument("--older-than", type=float, metavar="DAYS", help="gc: also remove entries not used for DAYS")
    p.set_defaults(func=cmd_cache)
    for ep in sorted(entry_points(group=COMMANDS_GROUP), key=lambda e: e.name):
        ep.load()(sub)
    return parser


def _positive(text: str) -> int:
    value = int(text) if text.strip().lstrip("-").isdigit() else None
    if value is None or value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number of 1 or more, not {text!r}")
    return value


def _not_negative(text: str) -> int:
    value = int(text) if text.strip().lstrip("-").isdigit() else None
    if value is None or value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number of 0 or more, not {text!r}")
    return value


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("celtex")
    except PackageNotFoundError:
        return "(not installed)"


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse printed a usage error (2), or --help / --version (0)
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    try:
        return args.func(args)
    except ShotError as exc:
        print(f"celtex: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (FrameSpecError, MissingExtra, PluginError) as exc:
        print(f"celtex: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except NodeFailure as exc:
        print(f"celtex: error: {exc}", file=sys.stderr)
        return EXIT_NODE_FAILED


if __name__ == "__main__":
    sys.exit(main())
