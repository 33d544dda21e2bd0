"""Shared fixtures: the real test material in ../shared/testdata (skipped when absent)."""

from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parent.parent
TESTDATA = PROJECT_ROOT.parent / "shared" / "testdata"


@pytest.fixture
def testdata() -> Path:
    """The folder of real files nobody here made; skips the test when it is absent."""
    if not TESTDATA.is_dir():
        pytest.skip(f"real test material not found at {TESTDATA} (it lives beside the project, in shared/testdata)")
    return TESTDATA
