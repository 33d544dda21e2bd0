"""A shot survives a move of itself and of celtex: the standard graph is a search path
(``@celtex/standard_graph.usda@``) that USD's resolver finds wherever celtex is installed."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from pxr import Sdf

ROOT = Path(__file__).resolve().parent.parent
BALL = ROOT / "sample_shots" / "ball"


def _celtex(package_parent: Path, *args: str) -> subprocess.CompletedProcess:
    """``celtex`` run from the copy of the package under ``package_parent`` (not this checkout)."""
    env = {k: v for k, v in os.environ.items() if k != "CELTEX_NODE_MODULES"}
    env["PYTHONPATH"] = str(package_parent)
    code = ("import sys, celtex.nodes; from celtex.graph.cli import main; "
            "print('celtex.nodes from', celtex.nodes.__file__); sys.exit(main(sys.argv[1:]))")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=600)


def test_a_new_shot_renders_after_the_shot_and_celtex_move(tmp_path):
    installed = tmp_path / "site-a"
    for part in ("graph", "nodes", "schemas"):
        shutil.copytree(ROOT / part, installed / "celtex" / part, ignore=shutil.ignore_patterns("__pycache__"))
    work = tmp_path / "work"
    work.mkdir()
    for name in ("model.usda", "camera.usda", "texture.png"):
        shutil.copy(BALL / name, work / name)
    shutil.copytree(BALL / "art", work / "art")
    made = _celtex(installed, "new", str(work / "shot"), "--model", str(work / "model.usda"), "--camera",
                   str(work / "camera.usda"), "--art", str(work / "art/####.png"), "--texture",
                   str(work / "texture.png"), "--frames", "1-12")
    assert made.returncode == 0, made.stderr
    assert f"celtex.nodes from {installed}" in made.stdout
    shutil.copy(BALL / "markers.usda", work / "shot" / "markers.usda")  # the artist's strokes and pairs
    layer = Sdf.Layer.OpenAsAnonymous(str(work / "shot" / "shot.usda"))
    assert list(layer.subLayerPaths)[-1] == "celtex/standard_graph.usda"
    del layer

    moved_celtex, moved_work = tmp_path / "site-b", tmp_path / "elsewhere" / "work"
    installed.rename(moved_celtex)  # the virtual environment (or the checkout) moves
    moved_work.parent.mkdir()
    work.rename(moved_work)         # and so does the shot, with its inputs
    run = _celtex(moved_celtex, "render", str(moved_work / "shot" / "shot.usda"), "--frames", "1", "--quiet")
    assert run.returncode == 0, run.stderr
    assert f"celtex.nodes from {moved_celtex}" in run.stdout
    assert (moved_work / "shot" / "render" / "frame.0001.png").is_file()
