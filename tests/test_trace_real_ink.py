"""Trace on real line art: the JoSTC drawings, clean and rough (paper §4.4, issue 12).

Reference lines come from the ink itself (tests/lineart_reference.py: thinning, lines
followed through unambiguous junctions, sub-pixel centring across the line), never from the
trace. Each becomes rough strokes with points 5-8 px to random sides (seeded), traced and
fitted at the nodes' defaults. One frame of each drawing is measured here;
bench/bench_trace_lineart.py measures all 14 with more strokes.
"""

from pathlib import Path

import numpy as np
import pytest
from lineart_reference import (
    all_centrelines, densify, displaced_stroke, line_following, line_kind, reference_lines, scan_coverage, thin,
)
from scipy.spatial import cKDTree

from celtex.nodes.fit import fit_trace
from celtex.nodes.trace import scissors_cost, trace_stroke

FRAMES = ("2-1", "3-1", "rough/21-3", "rough/25-1")  # arm, whip, round-bodied character, mannequin


_TRACED: dict[str, list[dict]] = {}


@pytest.fixture
def traced(testdata: Path) -> dict[str, list[dict]]:
    """Per kind of line (single, doubled, crowded), per stroke: distances and fit outcome
    (computed once for the module)."""
    if not _TRACED:
        _TRACED.update(_trace_frames(testdata / "lineart/jostc"))
    return _TRACED


def _trace_frames(root: Path) -> dict[str, list[dict]]:
    rows: dict[str, list[dict]] = {"single": [], "doubled": [], "crowded": []}
    for frame in FRAMES:
        coverage = scan_coverage(root / f"{frame}.png")
        cost, ink_lines = scissors_cost(coverage), all_centrelines(coverage)
        for k, line in enumerate(reference_lines(coverage)):
            stroke, made_from = displaced_stroke(line, np.random.default_rng([k, sum(map(ord, frame))]))
            chain = trace_stroke(coverage, stroke, cost=cost).chain
            d_ink = ink_lines.query(chain)[0]
            kinks = []
            fit_trace(chain, on_kink=kinks.append)  # raises FitError on failure
            rows[line_kind(line)].append({
                "frame": frame, "line": k, "d_ink": d_ink, "d_own": cKDTree(densify(line.centre, 0.1)).query(chain)[0],
                "kinks": kinks, "following": line_following(line, chain, d_ink, made_from),
            })
    return rows


def _all(rows: list[dict], key: str) -> np.ndarray:
    return np.concatenate([r[key] for r in rows])


def test_reference_centreline_of_a_drawn_line_is_its_centre() -> None:
    """The yardstick itself, on a line whose centre is known: a 3-px anti-aliased arc."""
    y, x = np.mgrid[0:160, 0:160] + 0.5
    radius = np.hypot(x - 80, y - 170)
    coverage = np.clip(3 / 2 + 0.5 - np.abs(radius - 120), 0, 1)
    (line,) = reference_lines(coverage)
    error = np.abs(np.hypot(line.centre[:, 0] - 80, line.centre[:, 1] - 170) - 120)
    assert line.length > 150 and error.mean() < 0.02 and error.max() < 0.08  # 159 px, 0.006 / 0.04 measured
    assert thin(coverage >= 0.5).sum() < 1.05 * line.length + 2 * 5 + 2  # one pixel wide: 159 px, trim 5 each end


def test_traces_of_single_lines_lie_on_the_ink(traced) -> None:
    single = traced["single"]
    assert len(single) >= 12  # 16 strokes measured
    d_ink = _all(single, "d_ink")
    # The target is 0.5 px mean; a chain at pixel centres cannot do much better than
    # 0.25 on lines at every angle. (Before: 0.81 / 4.9 / 8.7 on the clean frames, strokes
    # 8 px off left unsnapped at snap_radius 7.)
    assert d_ink.mean() < 0.3 and np.percentile(d_ink, 95) < 0.55 and d_ink.max() < 2.0  # 0.26 / 0.49 / 1.44
    d_own = _all(single, "d_own")
    assert np.percentile(d_own, 95) < 0.55  # 0.48 measured: on the very line the stroke was drawn over


def test_traces_stay_off_the_paper_between_doubled_lines(traced) -> None:
    """Where another line runs 3-10 px beside the reference (the strap of the round-bodied
    character drawn twice, sketchy contours), no trace point lies on the paper between."""
    rows = [r for kind in traced.values() for r in kind]
    on_doubled = np.concatenate([r["d_ink"][r["following"].doubled] for r in rows])
    assert len(on_doubled) > 300  # 394 trace points measured
    assert np.mean(on_doubled > 1.5) < 0.02  # 0 measured (before: 15 % on the rough frames)


def test_traces_follow_one_line_where_a_line_is_doubled(traced) -> None:
    """On the rough frames' doubled lines (the round-bodied character's cape, its strap) each
    trace stays on one line: the one its stroke was made from, or the other all along."""
    doubled = [r["following"] for r in traced["doubled"]]
    assert len(doubled) >= 4  # 4 strokes over doubled lines (21-3 lines 4-7)
    assert not any(f.switched or f.switched_by_side for f in doubled)  # before: 21-3 line 6 switched at the cape's corner
    assert min(f.consistency for f in doubled) > 0.95  # 1.0 measured (before: 0.905)
    # over every stroke that runs beside a doubled stretch somewhere (23), one crowded one still
    # leaves its line for a line meeting it (21-3 line 9; before, 21-3 line 6 as well)
    rows = [r for kind in traced.values() for r in kind if r["following"].doubled.any()]
    assert len(rows) >= 20 and sum(r["following"].switched for r in rows) <= 1  # 23 strokes, 1 switched
    assert np.median([r["following"].consistency for r in rows]) == 1.0


def test_no_trace_fails_the_fit_at_default_settings(traced) -> None:
    rows = [r for kind in traced.values() for r in kind]
    assert len(rows) >= 30  # 36 strokes, each fitted in the fixture: a FitError would have failed it
    assert sum(bool(r["kinks"]) for r in rows) <= 1  # 0 measured: spikes are cut in the trace
