"""Trace on real line art: how close to the ink, and whether doubled lines are followed (§4.4).

    .venv/bin/python bench/bench_trace_lineart.py [--seeds 3] [--set clean|rough|all] [--strokes] [--json]

On the JoSTC drawings in ../shared/testdata/lineart/jostc/ (clean: the arm ``2-*``, the whip
``3-*``; rough: the round-bodied character ``21-*``, the mannequin ``25-*``), reference lines
are found from the ink alone (tests/lineart_reference.py: thinning, junction cuts, sub-pixel
centring across the line). Each becomes rough strokes, points every 20 px moved 5–8 px to a
random side (seeded), traced at the node's defaults on the scan node's default matte, and
fitted at the fit node's defaults. Printed per set and per kind of line:

* ``d_ink`` — distance (px) of the trace's points to the nearest ink centreline (mean, p95, max);
* ``d_own`` — the same to the reference line the stroke was made from (single lines);
* ``paper`` — the share of trace points more than 1.5 px from every centreline (blank paper);
* ``switched`` — strokes whose trace changes line where the reference is doubled (another
  line 3–10 px beside it): runs of at least 3 px both on the reference (within 2 px) and on
  the other line;
* ``consistency`` — per stroke, the share of its trace on those stretches that lies on the
  one line it mostly follows (the least over the strokes is printed);
* ``side`` and its ``consist`` — the same two with the stretches taken apart by the side of
  the reference the other line lies on. Where two lines of a doubled pair merge, the
  reference (a line followed straight through the junction) may run from the one line of
  the pair onto the other: at the corners of the round-bodied character's cape it comes
  down the inner line and leaves along the outer one. A trace that keeps to one line there,
  the outer all along (as ``prefer=outer`` does), has a run on each and counts as
  switching; taken by side it does not, while a trace that leaves a line for the other one
  beside it still does;
* ``between`` — of the trace's points on doubled stretches, those on the paper (more than
  1.5 px from every centreline), over all of them: crossing between the two lines;
* ``fit_fail`` — traces the fit could not fit at its default max_error; ``kinks`` — fits
  that relaxed their bound at a kink.

Kinds of line: ``single`` (other ink within 12 px across it along ≤ 10 % of its length),
``doubled`` (another line 3–10 px beside it along ≥ 60 % of its length), ``crowded`` (the
rest). The issue's target: d_ink mean ≤ 0.5 px on single lines, no switches on doubled lines,
no fit failure. ``--strokes`` lists every stroke over a doubled line, and any switching
stroke, with its figures. Nothing is asserted here; tests/test_trace_real_ink.py holds the bounds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import numpy as np  # noqa: E402
from lineart_reference import (  # noqa: E402
    all_centrelines, densify, displaced_stroke, line_following, line_kind, reference_lines, scan_coverage,
)
from scipy.spatial import cKDTree  # noqa: E402

from celtex.nodes.fit import FitError, fit_trace  # noqa: E402
from celtex.nodes import trace as trace_module  # noqa: E402
from celtex.nodes.trace import scissors_cost, trace_stroke  # noqa: E402

LINEART = HERE.parent.parent / "shared" / "testdata" / "lineart" / "jostc"
SETS = {"clean": ["2-0", "2-1", "2-2", "3-0", "3-1", "3-2", "3-3"],
        "rough": ["rough/21-0", "rough/21-1", "rough/21-2", "rough/21-3", "rough/25-0", "rough/25-1", "rough/25-2"]}
OFF_INK = 1.5   # px: farther than this from every centreline is blank paper
STEP = 0.1      # px: reference centrelines are resampled this finely for distances


def measure_stroke(coverage, cost, ink_tree, line, stroke, made_from, trace_options) -> dict:
    """Trace one stroke and score it: distances to the ink and to its own line, how it
    follows that line where it is doubled (``line_following``: switched, consistency, and
    the same taken apart by the side the other line lies on), points on the paper between
    doubled lines, and the fit at its defaults."""
    result = trace_stroke(coverage, stroke, cost=cost, **trace_options)
    chain = result.chain
    d_ink = ink_tree.query(chain)[0]
    d_own = cKDTree(densify(line.centre, STEP)).query(chain)[0]
    following = line_following(line, chain, d_ink, made_from, step=STEP)
    between = int(np.count_nonzero(d_ink[following.doubled] > OFF_INK))
    try:
        kinks = []
        fit_trace(chain, on_kink=kinks.append)
        fit = "kink" if kinks else "ok"
    except FitError:
        fit = "fail"
    return {"d_ink": d_ink, "d_own": d_own, "paper": float(np.mean(d_ink > OFF_INK)),
            "switched": following.switched, "consistency": following.consistency,
            "switched_by_side": following.switched_by_side, "consistency_by_side": following.consistency_by_side,
            "fit": fit, "between": between, "doubled_px": int(following.doubled.sum())}


def _summary(rows: list[dict]) -> dict:
    if not rows:
        return {"strokes": 0}
    d_ink = np.concatenate([r["d_ink"] for r in rows])
    d_own = np.concatenate([r["d_own"] for r in rows])
    return {
        "strokes": len(rows),
        "d_ink": [round(float(d_ink.mean()), 3), round(float(np.percentile(d_ink, 95)), 3), round(float(d_ink.max()), 3)],
        "d_own": [round(float(d_own.mean()), 3), round(float(np.percentile(d_own, 95)), 3), round(float(d_own.max()), 3)],
        "paper": round(float(np.mean([r["paper"] for r in rows])), 4),
        "paper_max": round(float(max(r["paper"] for r in rows)), 4),
        "switched": int(sum(r["switched"] for r in rows)),
        "switched_by_side": int(sum(r["switched_by_side"] for r in rows)),
        "doubled_px": int(sum(r["doubled_px"] for r in rows)),
        "between_px": int(sum(r["between"] for r in rows)),
        "between_max": int(max(r["between"] for r in rows)),
        "consistency_min": round(float(min(r["consistency"] for r in rows)), 3),
        "consistency_by_side_min": round(float(min(r["consistency_by_side"] for r in rows)), 3),
        "fit_fail": int(sum(r["fit"] == "fail" for r in rows)),
        "kinks": int(sum(r["fit"] == "kink" for r in rows)),
    }


def run(names: list[str], seeds: int, trace_options: dict, strokes: list[str] | None = None) -> dict[str, dict]:
    """Per kind of line, the summary of its strokes' figures; with ``strokes`` a list, one
    line per stroke over a doubled line or switching is appended to it."""
    by_kind: dict[str, list[dict]] = {"single": [], "doubled": [], "crowded": []}
    for name in names:
        coverage = scan_coverage(LINEART / f"{name}.png")
        cost = scissors_cost(coverage)
        ink_tree = all_centrelines(coverage)
        for k, line in enumerate(reference_lines(coverage)):
            for seed in range(seeds):
                rng = np.random.default_rng([seed, k, sum(map(ord, name))])
                row = measure_stroke(coverage, cost, ink_tree, line, *displaced_stroke(line, rng), trace_options)
                kind = line_kind(line)
                by_kind[kind].append(row)
                if strokes is not None and (kind == "doubled" or row["switched"] or row["switched_by_side"]):
                    strokes.append(f"{name:11} line {k:2d} seed {seed} {kind:8} consistency {row['consistency']:.3f}"
                                   f"{' switched' if row['switched'] else '':9} by side {row['consistency_by_side']:.3f}"
                                   f"{' switched' if row['switched_by_side'] else '':9} d_ink {row['d_ink'].mean():.3f}/"
                                   f"{row['d_ink'].max():.2f} fit {row['fit']}")
    return {kind: _summary(rows) for kind, rows in by_kind.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=3, help="strokes per reference line")
    parser.add_argument("--set", choices=("clean", "rough", "all"), default="all")
    parser.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                        help="a trace_stroke keyword (snap_radius=10) or a constant of celtex.nodes.trace "
                             "(SNAP_DISTANCE_COST=0.2) to try; repeatable")
    parser.add_argument("--json", action="store_true", help="print one JSON line only")
    parser.add_argument("--strokes", action="store_true",
                        help="also print one line per stroke over a doubled line, or switching line")
    args = parser.parse_args()
    if not LINEART.is_dir():
        sys.exit(f"bench_trace_lineart: no line art at {LINEART}")
    options, constants = {}, {}
    for item in args.option:
        key, value = item.split("=", 1)
        value = float(value) if value.replace(".", "", 1).isdigit() else value
        (constants if key.isupper() else options)[key] = value
    for key, value in constants.items():  # a module constant of celtex.nodes.trace, e.g. SNAP_DISTANCE_COST
        if not hasattr(trace_module, key):
            sys.exit(f"bench_trace_lineart: celtex.nodes.trace has no {key}")
        setattr(trace_module, key, value)
    start = time.perf_counter()
    strokes: list[str] = []
    results = {s: run(SETS[s], args.seeds, options, strokes) for s in (SETS if args.set == "all" else [args.set])}
    results["options"] = {**options, **constants}
    results["seconds"] = round(time.perf_counter() - start, 1)
    if not args.json:
        print(f"trace on JoSTC line art, strokes 5-8 px off, {args.seeds} per line; options {results['options'] or 'defaults'}")
        print(f"{'set':6} {'kind':8} {'n':>4} {'d_ink mean/p95/max':>20} {'d_own mean/p95/max':>20} "
              f"{'paper':>7} {'switch':>6} {'consist':>7} {'side':>4} {'consist':>7} {'between':>11} {'fitfail':>7} "
              f"{'kinks':>5}")
        for s in SETS:
            for kind, r in results.get(s, {}).items():
                if not r.get("strokes"):
                    continue
                print(f"{s:6} {kind:8} {r['strokes']:4d} {'/'.join(map(str, r['d_ink'])):>20} "
                      f"{'/'.join(map(str, r['d_own'])):>20} {r['paper']:7.4f} {r['switched']:6d} "
                      f"{r['consistency_min']:7.3f} {r['switched_by_side']:4d} {r['consistency_by_side_min']:7.3f} "
                      f"{r['between_px']:5d}/{r['doubled_px']:<5d} {r['fit_fail']:7d} {r['kinks']:5d}")
        if args.strokes:
            print("\n".join(strokes))
    print(json.dumps(results))


if __name__ == "__main__":
    main()
