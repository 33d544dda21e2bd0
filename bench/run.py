"""``make bench``: every measurement in its own process, one markdown report, PNG plots.

    .venv/bin/python bench/run.py [--quick]

Runs stages.py (per-stage timings at 512², 1024², 2048² with a 20k-triangle carpet, and at
1024² with about 2k, 20k and 200k triangles), shot.py (the ball shot cold, warm and after a
one-stroke edit, with 1 and 2 local workers, and with Dask where ``celtex render`` has
``--scheduler``), quality.py (the ground-truth yardstick), coherence.py (swimming and
boiling on ground-truth sequences) and the per-stage scripts
bench_*.py, each as a separate Python process so that no measurement inherits another's
caches, compiled shaders or memory. It prints the report and writes it, with the raw
results (results.json), the plots and the quality pictures, to bench/results/.
``--quick`` runs one repeat of each timing (for trying the runner out). A full run takes
about 10 minutes on a 2-core machine, and bench_markers_auto.py (markers rebuilt on the three
sample shots three ways, each rendered) about 15 more.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
CELTEX = Path(sys.executable).with_name("celtex")
RESOLUTIONS, TRIANGLES = (512, 1024, 2048), (2_000, 20_000, 200_000)
BASE_TRIANGLES, BASE_SIZE = 20_000, 1024
QUALITY_CASES = ("control", "ball", "stairs", "curl", "stairs-posed", "curl-posed")
COHERENCE_SEQUENCES = ("ball-bounce", "curl-roll")
STAGES = ("uv_render", "silhouette", "fit", "ghostbust", "trace", "warp", "render", "composite")


FAILURES: list[str] = []  # measurements that failed: reported, and make bench exits 1


def measure(script: str, *args: str) -> dict | None:
    """Run one measurement script in a fresh process; its last stdout line is its JSON result.
    A failing one is recorded in FAILURES (its command and last error line) and gives None,
    so the other measurements still run and report."""
    command = f"{script} {' '.join(args)}"
    print(f"bench: {command}", file=sys.stderr, flush=True)
    done = subprocess.run([sys.executable, str(HERE / script), *args], cwd=HERE, capture_output=True, text=True)
    if done.returncode != 0:
        print(done.stderr, file=sys.stderr)
        last = (done.stderr.strip().splitlines() or ["(no message)"])[-1]
        FAILURES.append(f"`{command}` exited {done.returncode}: {last}")
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def transcript(script: Path) -> str:
    """The printed output of one of the per-stage scripts (bench_*.py), run in its own process."""
    print(f"bench: {script.name}", file=sys.stderr, flush=True)
    done = subprocess.run([sys.executable, str(script)], cwd=HERE, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"bench: {script.name} failed ({done.returncode}):\n{done.stderr}")
    return done.stdout.rstrip()


def has_dask_scheduler() -> bool:
    """Whether ``celtex render`` takes ``--scheduler`` (Dask support, another issue's)."""
    done = subprocess.run([str(CELTEX), "render", "--help"], capture_output=True, text=True)
    return "--scheduler" in done.stdout


def gl_renderer() -> str:
    done = subprocess.run([sys.executable, "-c", "from celtex.nodes.gl import gl_context; "
                           "i = gl_context().info; print(i['GL_RENDERER'], '/', i['GL_VERSION'])"],
                          capture_output=True, text=True)
    return done.stdout.strip() or "unavailable"


def ms(s: dict) -> str:
    """A timing spread in milliseconds: median (min–max)."""
    return f"{s['median'] * 1e3:.0f} ({s['min'] * 1e3:.0f}–{s['max'] * 1e3:.0f})"


def seconds(s: dict) -> str:
    return f"{s['median']:.2f} ({s['min']:.2f}–{s['max']:.2f})"


def stage_table(rows: list[dict]) -> list[str]:
    lines = ["| image | triangles | vertices | " + " | ".join(STAGES) + " | total |",
             "|---" * (len(STAGES) + 4) + "|"]
    for r in rows:
        total = sum(r["stages"][name]["median"] for name in STAGES)
        cells = " | ".join(ms(r["stages"][name]) for name in STAGES)
        lines.append(f"| {r['size']}² | {r['triangles']} | {r['vertices']} | {cells} | {total * 1e3:.0f} |")
    return lines


def warp_table(rows: list[dict]) -> list[str]:
    lines = ["| vertices | marker samples | warp s | Mvertex-samples/s | time ratio to previous | vertex ratio |",
             "|---|---|---|---|---|---|"]
    previous = None
    for r in rows:
        t = r["stages"]["warp"]["median"]
        ratio = "" if previous is None else f"{t / previous[0]:.1f}× | {r['vertices'] / previous[1]:.1f}×"
        lines.append(f"| {r['vertices']} | {r['marker_samples']} | {t:.3f} | "
                     f"{r['warp_vertex_samples_per_s'] / 1e6:.0f} | {ratio or ' | '} |")
        previous = (t, r["vertices"])
    return lines


def shot_table(rows: list[dict]) -> list[str]:
    lines = ["| scheduler | workers | frames | cold s | warm s | one-stroke edit s | frames/s (cold) | speed-up |",
             "|---|---|---|---|---|---|---|---|"]
    base = rows[0]["fps"] if rows else 1.0
    for r in rows:
        lines.append(f"| {r['scheduler']} | {r['workers']} | {r['frames']} | {seconds(r['cold'])} | "
                     f"{seconds(r['warm'])} | {seconds(r['edit'])} | {r['fps']:.2f} | {r['fps'] / base:.2f}× |")
    return lines


def quality_table(rows: list[dict]) -> list[str]:
    lines = ["| case | method | mean \\|Δst\\| | p95 \\|Δst\\| | wrong side of a fold | coverage error | "
             "outline to the truth's, px (mean / p95) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        for method, m in r["methods"].items():
            lines.append(f"| {r['case']} | {method} | {m['st_error_mean']:.4f} | {m['st_error_p95']:.4f} | "
                         f"{m['wrong_side']:.2%} | {m['coverage_error']:.2%} | "
                         f"{m['edge_distance_mean']:.2f} / {m['edge_distance_p95']:.2f} |")
    return lines


def coherence_table(rows: list[dict]) -> list[str]:
    lines = ["| sequence | method | swim inside (mean / p95) | swim along the outline | boil inside | "
             "boil along the outline | mean \\|Δst\\| |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        for method, m in r["methods"].items():
            pair = lambda name: f"{m[name + '_mean']:.4f} / {m[name + '_p95']:.4f}"  # noqa: E731
            lines.append(f"| {r['sequence']} ({r['frames']} frames) | {method} | {pair('swim_inside')} | "
                         f"{pair('swim_outline')} | {pair('boil_inside')} | {pair('boil_outline')} | "
                         f"{m['st_error_mean']:.4f} |")
    return lines


def plots(by_size: list[dict], by_triangles: list[dict], shots: list[dict], quality: list[dict]) -> list[str]:
    """Write the PNG plots of whatever measurements succeeded; their file names."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for rows, draw, name in ((by_size, lambda ax: _stages(ax, by_size, "size", "image width = height (px), "
                                                           "20k-triangle carpet"), "stages_by_resolution.png"),
                             (by_triangles, lambda ax: _stages(ax, by_triangles, "triangles",
                                                               "model triangles, 1024² image"), "stages_by_triangles.png"),
                             (by_triangles[1:], lambda ax: _warp_growth(ax, by_triangles), "warp_growth.png"),
                             (shots, lambda ax: _shots(ax, shots), "shot.png")):
        if rows:
            fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
            draw(ax)
            fig.savefig(RESULTS / name, dpi=100)
            plt.close(fig)
            written.append(name)
    if quality:
        fig, axes = plt.subplots(1, 4, figsize=(14, 3.8), layout="constrained")
        _quality(axes, quality)
        fig.savefig(RESULTS / "quality.png", dpi=100)
        plt.close(fig)
        written.append("quality.png")
    return written


def _stages(ax, rows: list[dict], x: str, xlabel: str) -> None:
    import matplotlib.ticker
    import numpy as np

    xs = [r[x] for r in rows]
    for stage in STAGES:
        med = np.array([r["stages"][stage]["median"] for r in rows])
        lo = med - [r["stages"][stage]["min"] for r in rows]
        hi = np.array([r["stages"][stage]["max"] for r in rows]) - med
        ax.errorbar(xs, med, yerr=[lo, hi], marker="o", capsize=3, label=stage)
    ax.set(xscale="log", yscale="log", xlabel=xlabel, ylabel="seconds (median, min–max)",
           title="per-stage time of one frame (this run, this machine)")
    ax.set_xticks(xs, [str(v) for v in xs])
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.legend(fontsize=8, ncol=2)


def _warp_growth(ax, rows: list[dict]) -> None:
    import numpy as np

    v = np.array([r["vertices"] for r in rows], float)
    t = np.array([r["stages"]["warp"]["median"] for r in rows])
    slope = np.log(t[-1] / t[-2]) / np.log(v[-1] / v[-2])
    fixed, per_vertex = np.polyfit(v, t, 1)[::-1]
    ax.loglog(v, t, "o-", label=f"warp (log-log slope {slope:.2f} over the last two)")
    ax.loglog(v, fixed + per_vertex * v, "k:",
              label=f"{fixed * 1e3:.0f} ms + {per_vertex * 1e6:.1f} µs per vertex (least squares)")
    ax.set(xlabel="model vertices", ylabel="warp seconds (median)", title="warp time against vertex count")
    ax.legend()


def _shots(ax, rows: list[dict]) -> None:
    import numpy as np

    for k, phase in enumerate(("cold", "warm", "edit")):
        med = np.array([r[phase]["median"] for r in rows])
        err = [med - [r[phase]["min"] for r in rows], np.array([r[phase]["max"] for r in rows]) - med]
        ax.bar(np.arange(len(rows)) + (k - 1) * 0.27, med, 0.27, yerr=err, capsize=3, label=phase)
    ax.set_xticks(np.arange(len(rows)), [f"{r['scheduler']}\n{r['workers']} worker(s)" for r in rows])
    ax.set(ylabel="seconds (median, min–max)", title=f"ball shot, {rows[0]['frames']} frames")
    ax.legend()


def _quality(axes, rows: list[dict]) -> None:
    import numpy as np

    metrics = (("st_error_mean", "mean |Δst|"), ("st_error_p95", "p95 |Δst|"),
               ("wrong_side", "wrong side of a fold"), ("coverage_error", "coverage error"))
    methods = list(rows[0]["methods"])
    width = 0.8 / len(methods)
    for ax, (key, title) in zip(axes, metrics):
        for k, method in enumerate(methods):
            values = [r["methods"][method][key] for r in rows]
            ax.bar(np.arange(len(rows)) + (k - (len(methods) - 1) / 2) * width, values, width, label=method)
        ax.set_xticks(np.arange(len(rows)), [r["case"] for r in rows])
        ax.set_title(title)
    axes[0].legend(fontsize=8)
    axes[0].figure.suptitle("texture against ground truth, inside the drawing's outline (lower is better)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one repeat per timing")
    args = parser.parse_args()
    repeats = ["--repeats", "1" if args.quick else "5"]  # a frame's stages
    shot_repeats = ["--repeats", "1" if args.quick else "3"]  # a whole shot, three renders each
    RESULTS.mkdir(exist_ok=True)
    started = time.perf_counter()

    by_size = [measure("stages.py", "--size", str(s), "--triangles", str(BASE_TRIANGLES), *repeats,
                       *(["--picture", str(RESULTS / "stages_frame.png")] if s == BASE_SIZE else []))
               for s in RESOLUTIONS]
    by_triangles = [next((r for r in by_size if r and r["size"] == BASE_SIZE), None) if n == BASE_TRIANGLES else
                    measure("stages.py", "--size", str(BASE_SIZE), "--triangles", str(n), *repeats)
                    for n in TRIANGLES]
    shots = [measure("shot.py", "--workers", str(w), *shot_repeats) for w in (1, 2)]
    dask = has_dask_scheduler()
    if dask:
        shots.append(measure("shot.py", "--workers", "2", "--scheduler", "dask", *shot_repeats))
    quality = [measure("quality.py", "--case", case, "--figure", str(RESULTS / f"quality_{case}.png"))
               for case in QUALITY_CASES]
    coherence = [measure("coherence.py", "--sequence", name) for name in COHERENCE_SEQUENCES]
    by_size, by_triangles, shots, quality, coherence = ([r for r in rows if r is not None]
                                                        for rows in (by_size, by_triangles, shots, quality, coherence))
    transcripts = {p.name: transcript(p) for p in sorted(HERE.glob("bench_*.py"))}
    pngs = plots(by_size, by_triangles, shots, quality)

    now = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    report = [
        f"# celtex bench, {now}",
        "",
        f"Machine: {platform.node()}, {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"Python {platform.python_version()}, OpenGL {gl_renderer()}.",
        "",
        "**These timings compare only with each other: same run, same machine** (and other work on the "
        f"machine shows in them). Each is the median of {repeats[1]} runs for a frame's stages and "
        f"{shot_repeats[1]} for a shot (min–max in brackets), every measurement in its own process; "
        "stage timings use one BLAS thread.",
        "",
        "## Per-stage time of one frame (ms)",
        "",
        "The curled carpet (`bench/scenes.py`, six kinds of marker, a self-occluding roll) with a drawing "
        "made by bending its markers; world-distance warp with 256 samples per marker; render 4×4 "
        "supersampled. `fit` covers the model chains and the traced strokes. The 1024² frame: "
        "`stages_frame.png`.",
        "",
        *stage_table(by_size + [r for r in by_triangles if r["triangles_asked"] != BASE_TRIANGLES]),
        "",
        "## The warp against vertex count",
        "",
        *warp_table(by_triangles),
        "",
        "## The ball shot (`sample_shots/ball`) through `celtex render`",
        "",
        "Wall-clock seconds of the whole command (start-up included): cold cache, warm (nothing changed), "
        "and after moving frame 2's outline stroke one pixel."
        + ("" if dask else " Dask: `celtex render` has no `--scheduler` yet, so no Dask row."),
        "",
        *shot_table(shots),
        "",
        "## Quality on ground truth (`bench/quality.py`)",
        "",
        "Drawing = the deformed model's outline, truth = its uv-image; markers found by celtex on the "
        "truth and paired with the undeformed model's curves through the same st. |Δst| in st units "
        "(0.01 = 1 % of the texture); wrong side: the truth model faces the other way at the estimated st; "
        "coverage error: pixels in exactly one of the estimate and the outline, over the outline's area; "
        "outline: distance from the estimate's outline pixels to the truth's. The posed cases' crude model "
        "is posed roughly in 3-D as the paper intends (stairs folded down 3 steps for 4, the curl rolled to 70 %).",
        "",
        *quality_table(quality),
        "",
        "Pictures: " + ", ".join(f"`quality_{c}.png`" for c in QUALITY_CASES) + "; plots: "
        + ", ".join(f"`{p}`" for p in pngs) + ".",
        "",
        "## Temporal coherence on ground-truth sequences (`bench/coherence.py`)",
        "",
        "Each frame as above, the drawing and the crude model moving at a steady rate. Swim: the change "
        "from one frame to the next of the texture's slip (estimate − truth) at a surface point, the truth's "
        "own motion taken out (`tests/temporal_coherence.py`); boil: its second difference, the jitter left "
        "once a steady drift is taken out. st units; a slip fixed on the surface measures about 0.0002.",
        "",
        *coherence_table(coherence),
        "",
        "## Per-stage scripts",
        "",
    ]
    for name, text in transcripts.items():
        report += [f"### {name}", "", "```", text, "```", ""]
    if FAILURES:
        report += ["## Failed measurements", "", *(f"- {f}" for f in FAILURES), ""]
    report.append(f"Whole bench: {time.perf_counter() - started:.0f} s.")
    text = "\n".join(report) + "\n"
    (RESULTS / "bench.md").write_text(text)
    (RESULTS / "results.json").write_text(json.dumps({"stages_by_size": by_size, "stages_by_triangles": by_triangles,
                                                      "shot": shots, "quality": quality,
                                                      "coherence": coherence}, indent=1))
    print(text)
    if FAILURES:
        sys.exit(f"bench: {len(FAILURES)} measurement(s) failed (listed at the end of the report)")


if __name__ == "__main__":
    main()
