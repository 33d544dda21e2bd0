"""The ``celtex`` command.

Exit codes: 0 success; 1 a node failed (the message names node, frame, file and cause);
2 bad usage or an invalid shot.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .cache import Cache
from .declare import describe
from .errors import MissingExtra, NodeFailure
from .frames import FrameSpecError, parse_frames
from .registry import registry
from .shot import ShotError, load_shot

EXIT_OK, EXIT_NODE_FAILED, EXIT_USAGE = 0, 1, 2


def _shot_and_cache(args):
    from .containment import check_outputs

    shot = load_shot(args.shot, cache_dir=args.cache)
    check_outputs(shot, args.out)  # before the cache folder is made: an invalid shot leaves no trace
    return shot, Cache(shot.cache_dir)


def cmd_render(args) -> int:
    from .execute import render

    shot, cache = _shot_and_cache(args)
    frames = parse_frames(args.frames) if args.frames else shot.frames
    outside = sorted(set(frames) - set(shot.frames))
    if outside:
        print(f"celtex: frames {outside} are outside the shot's range {shot.frames[0]}-{shot.frames[-1]}", file=sys.stderr)
        return EXIT_USAGE
    if (args.batch is not None or args.retries) and args.scheduler is None or (args.batch or 1) < 1 or args.retries < 0:
        print("celtex: --batch (at least 1) and --retries (at least 0) go with --scheduler", file=sys.stderr)
        return EXIT_USAGE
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
    for sheet in report.sheets:
        print(f"  contact sheet: {sheet}")
    for failure in report.failures:
        print(f"celtex: error: {failure}", file=sys.stderr)
    return EXIT_NODE_FAILED if report.failures else EXIT_OK


def cmd_frame(args) -> int:
    args.frames = str(args.frame)
    args.no_sheets = True  # farm tasks run frames at once: sheets are for `render` and `contact-sheet`
    return cmd_render(args)


def cmd_graph(args) -> int:
    shot = load_shot(args.shot, cache_dir=args.cache)
    if args.dot:
        print("digraph celtex {\n  rankdir=LR;\n  node [shape=box, fontname=Helvetica];")
        for path, node in shot.nodes.items():
            varying = shot.time_varying_params(node)
            label = f"{path.rsplit('/', 1)[-1]}\\n({node.type.name})" + (f"\\nanimated: {', '.join(varying)}" if varying else "")
            print(f'  "{path}" [label="{label}"];')
            for name, wires in node.wires.items():
                for w in wires:
                    print(f'  "{w.node}" -> "{path}" [label="{w.output} → {name}"];')
        print("}")
        return EXIT_OK
    print(f"shot {shot.path}  frames {shot.frames[0]}-{shot.frames[-1]}  resolution {shot.resolution[0]}x{shot.resolution[1]}")
    for path, node in shot.nodes.items():
        print(f"{path}  ({node.type.name} v{node.type.version}{', frame-varying' if node.type.frame_varying else ''})")
        for name, wires in node.wires.items():
            for w in wires:
                print(f"    inputs:{name} <- {w.node}.outputs:{w.output}")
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
    from .schema import builtin_node_types, generate

    usda, plug = generate(builtin_node_types())
    out = Path(args.out)
    targets = {out / "generatedSchema.usda": usda, out / "plugInfo.json": plug}
    if args.check:
        stale = [str(p) for p, text in targets.items() if not p.exists() or p.read_text() != text]
        if stale:
            print(f"celtex: schema out of date: {', '.join(stale)}; run `celtex schema`", file=sys.stderr)
            return EXIT_NODE_FAILED
        print("schema up to date")
        return EXIT_OK
    for path, text in targets.items():
        path.write_text(text)
        print(f"wrote {path}")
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
    frames = parse_frames(args.frames) if args.frames else shot.frames
    outside = sorted(set(frames) - set(shot.frames))
    if outside or (args.batch is not None and args.batch < 1):
        why = f"frames {outside} are outside the shot's range {shot.frames[0]}-{shot.frames[-1]}" if outside else "--batch must be at least 1"
        print(f"celtex: {why}", file=sys.stderr)
        return EXIT_USAGE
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


def cmd_contact_sheet(args) -> int:
    from .containment import check_outputs
    from .execute import write_sheets

    shot = load_shot(args.shot, cache_dir=args.cache)
    check_outputs(shot, args.out)
    for sheet in write_sheets(shot, args.out):
        print(f"contact sheet: {sheet}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="celtex", description="Texture mapping for cel animation, as a cached node graph.")
    sub = parser.add_subparsers(dest="command", required=True)

    def shot_command(name, help_text):
        p = sub.add_parser(name, help=help_text)
        p.add_argument("shot", help="the shot layer (shot.usda)")
        p.add_argument("--cache", help="cache folder (default: the shot's cacheDir, $CELTEX_CACHE, or .celtex/cache beside the shot)")
        return p

    for name, help_text in (("render", "render frames of a shot"), ("frame", "render one frame in this process")):
        p = shot_command(name, help_text)
        if name == "render":
            p.add_argument("--frames", help="frames to render, e.g. 1-23,30-40x2 (default: the shot's range)")
            p.add_argument("--workers", type=int, help="local worker processes (default 1; with --scheduler dask, one per core)")
            p.add_argument("--scheduler", metavar="dask|tcp://HOST:PORT",
                           help="run on Dask distributed: a local cluster (dask) or an existing scheduler's address")
            p.add_argument("--batch", type=int, metavar="N", help="with --scheduler: N frames per Dask task (default: one task per node and frame)")
            p.add_argument("--retries", type=int, default=0, metavar="N",
                           help="with --scheduler: run a task lost with a dying worker (or that raised) again up to N times")
            p.add_argument("--no-sheets", action="store_true",
                           help="do not restack the contact sheets (farm batches; `celtex contact-sheet` does it after)")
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
    p.add_argument("--batch", type=int, metavar="N", help="N frames per task (default: one task per frame)")
    p.add_argument("-o", "--output", type=Path, help="file to write (default: standard output)")
    p.set_defaults(func=cmd_jobspec)
    p = shot_command("graph", "print the shot's node graph")
    p.add_argument("--dot", action="store_true", help="write Graphviz text")
    p.set_defaults(func=cmd_graph)
    p = shot_command("contact-sheet", "stack the rendered frames of the shot's sheet outputs again")
    p.add_argument("--out", type=Path, help="the folder the frames were rendered under (render --out)")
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
    p = sub.add_parser("schema", help="generate the USD codeless schema from the node declarations")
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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ShotError as exc:
        print(f"celtex: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (FrameSpecError, MissingExtra) as exc:
        print(f"celtex: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except NodeFailure as exc:
        print(f"celtex: error: {exc}", file=sys.stderr)
        return EXIT_NODE_FAILED


if __name__ == "__main__":
    sys.exit(main())
