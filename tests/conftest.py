"""Shared fixtures: the real test material in ../shared/testdata.

Where that folder is missing, the tests that read it skip, saying why; under CI (the
environment variable ``CI`` set, as every CI service sets it) they fail instead, so a CI run
that lost its test material cannot pass. ``CELTEX_TESTDATA`` points elsewhere.
"""

import os
import sys
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parent.parent
TESTDATA = Path(os.environ.get("CELTEX_TESTDATA") or PROJECT_ROOT.parent / "shared" / "testdata")


@pytest.fixture
def testdata() -> Path:
    """The folder of real files nobody here made; skips the test when it is absent (fails under CI)."""
    if not TESTDATA.is_dir():
        why = f"real test material not found at {TESTDATA} (it lives beside the project, in shared/testdata)"
        if os.environ.get("CI"):
            pytest.fail(f"{why}; CI is set, so this is a failure, not a skip")
        pytest.skip(why)
    return TESTDATA

# Colours are checked against the pinned built-in OCIO config, whatever $OCIO the machine sets.
os.environ.pop("OCIO", None)
# The engine's tests use toy node types from tests/toy_nodes.py, registered the way a
# studio's plugin module would be; subprocesses inherit this environment.
TESTS_DIR = Path(__file__).resolve().parent
os.environ["CELTEX_NODE_MODULES"] = "toy_nodes"
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTS_DIR), os.environ.get("PYTHONPATH")]))
if str(TESTS_DIR) not in sys.path:
    sys.path.insert(0, str(TESTS_DIR))

# celtex registers its USD schema and its layers' search path when it first loads a shot;
# tests that define celtex prims or open a shot's stage with USD directly need both first, as
# a host application would do at startup.
from celtex.graph.shot import prepare_usd  # noqa: E402

prepare_usd()
