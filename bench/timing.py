"""Shared helpers of the bench measurements: repeated timing and the one-line JSON result.

Every measurement script (stages.py, shot.py, quality.py) runs as its own process, started
by run.py, and prints exactly one JSON object on its last stdout line; run.py collects them.
Timings are medians of several runs with their spread (min and max), and only compare
within one run of ``make bench`` on one machine.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any


def spread(seconds: list[float]) -> dict[str, float]:
    """Median, min, max and count of a list of timings (seconds)."""
    return {"median": statistics.median(seconds), "min": min(seconds), "max": max(seconds), "n": len(seconds)}


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    """Seconds one call of ``fn`` takes (perf_counter), and its result."""
    start = time.perf_counter()
    result = fn()
    return time.perf_counter() - start, result


def emit(result: dict) -> None:
    """Print the measurement's result as the last line of stdout, for run.py."""
    sys.stdout.write(json.dumps(result) + "\n")
    sys.stdout.flush()
