"""Helpers for tests that render the sample shots: a private copy, and the shot's own design."""

import importlib.util
import sys
from pathlib import Path

from celtex.graph.new_shot import copy_shot

SAMPLE_SHOTS = Path(__file__).resolve().parent.parent / "sample_shots"


def copy_sample_shot(name: str, dest: Path) -> Path:
    """A copy of ``sample_shots/<name>`` in ``dest``, composing like the original; its shot layer."""
    return copy_shot(SAMPLE_SHOTS / name / "shot.usda", dest / name)


def load_design(name: str):
    """The shot's ``make_shot.py`` (its designed drawings are the tests' independent truth),
    loaded under its own module name so several shots' designs can be used side by side."""
    spec = importlib.util.spec_from_file_location(f"{name}_make_shot", SAMPLE_SHOTS / name / "make_shot.py")
    module = sys.modules[spec.name] = importlib.util.module_from_spec(spec)  # dataclasses look it up
    spec.loader.exec_module(module)
    return module
