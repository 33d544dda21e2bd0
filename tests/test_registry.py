"""Node types come from the entry-point group, so a studio adds its own without forking."""

import os
import subprocess
import sys
import textwrap

from celtex.graph.registry import ENTRY_POINT_GROUP


def test_a_third_party_package_adds_node_types_through_the_entry_point_group(tmp_path):
    (tmp_path / "studio_nodes.py").write_text(textwrap.dedent("""
        from celtex.graph.declare import NodeType, Output, Param, WireKind

        class Blur(NodeType):
            name = "studio.blur"
            doc = "A studio's own node."
            params = (Param("radius", "float", 2.0, "blur radius"),)
            outputs = (Output("image", WireKind("blurred", "exr"), "the blurred image"),)

        def register(registry):
            registry.register(Blur)
    """))
    dist = tmp_path / "studio_nodes-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: studio-nodes\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nstudio = studio_nodes:register\n")
    env = {"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}
    out = subprocess.run([sys.executable, "-m", "celtex.graph.cli", "nodes"], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert "studio.blur (v1) — USD type CeltexStudioBlur" in out.stdout
    assert "param  radius" in out.stdout and "from studio_nodes" in out.stdout


def test_a_missing_optional_dependency_is_a_usage_error_naming_the_extra(tmp_path):
    # a Python where `distributed` cannot be imported: --scheduler says what to install
    from toy_shot import write_toy_shot

    shot = write_toy_shot(tmp_path / "s", frames=1)
    (tmp_path / "blocker").mkdir()
    (tmp_path / "blocker" / "distributed.py").write_text("raise ImportError('blocked', name='distributed')\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{tmp_path / 'blocker'}:{env['PYTHONPATH']}"
    out = subprocess.run([sys.executable, "-m", "celtex.graph.cli", "render", str(shot), "--scheduler", "dask",
                          "--quiet"], capture_output=True, text=True, env=env)
    assert out.returncode == 2, out.stderr
    assert "pip install 'celtex[farm]'" in out.stderr


def _cli(*args, env_extra: dict, pythonpath: str | None = None):
    env = dict(os.environ, **env_extra)
    if pythonpath:
        env["PYTHONPATH"] = f"{pythonpath}:{env['PYTHONPATH']}"
    return subprocess.run([sys.executable, "-m", "celtex.graph.cli", *args], capture_output=True, text=True, env=env)


def test_a_missing_plugin_module_is_a_usage_error_naming_it(tmp_path):
    from toy_shot import write_toy_shot

    shot = write_toy_shot(tmp_path / "s", frames=1)
    out = _cli("render", str(shot), "--quiet", env_extra={"CELTEX_NODE_MODULES": "toy_nodes,no_such"})
    assert out.returncode == 2, out.stderr
    assert "cannot load plugin module 'no_such' (from $CELTEX_NODE_MODULES): No module named 'no_such'" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_broken_entry_point_plugin_is_a_usage_error_naming_it(tmp_path):
    (tmp_path / "broken_nodes.py").write_text("def register(registry):\n    raise RuntimeError('no licence server')\n")
    dist = tmp_path / "broken_nodes-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-nodes\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\nbroken = broken_nodes:register\n")
    out = _cli("nodes", env_extra={}, pythonpath=str(tmp_path))
    assert out.returncode == 2, out.stderr
    assert ("cannot load plugin 'broken' (entry point broken_nodes:register in celtex.node_types): "
            "RuntimeError: no licence server") in out.stderr
    assert "Traceback" not in out.stderr
