"""The test material fixture: a missing ../shared/testdata skips locally and fails under CI."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent


@pytest.mark.parametrize("ci, outcome", [(None, "1 skipped"), ("true", "1 error")])
def test_missing_test_material_skips_locally_and_fails_under_ci(tmp_path, ci, outcome):
    (tmp_path / "test_reads_material.py").write_text("def test_reads(testdata):\n    assert testdata.is_dir()\n")
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["CELTEX_TESTDATA"] = str(tmp_path / "nowhere")
    if ci:
        env["CI"] = ci
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rse", "-p", "no:cacheprovider", "--rootdir", str(tmp_path),
                          "--confcutdir", str(TESTS_DIR), "-c", os.devnull, "-p", "conftest",
                          str(tmp_path / "test_reads_material.py")],
                         capture_output=True, text=True, env=env, cwd=TESTS_DIR)
    assert outcome in run.stdout, run.stdout + run.stderr
    assert "real test material not found at " + str(tmp_path / "nowhere") in run.stdout
    if ci:
        assert run.returncode == 1 and "CI is set, so this is a failure, not a skip" in run.stdout
    else:
        assert run.returncode == 0
