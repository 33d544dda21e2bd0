"""Node types come from the entry-point group, so a studio adds its own without forking."""

import subprocess
import sys
import textwrap

from celtex.graph.registry import ENTRY_POINT_GROUP


def test_a_third_party_package_adds_node_types_through_the_entry_point_group(tmp_path):
    (tmp_path / "studio_nodes.py").write_text(textwrap.dedent("""
        from celtex.graph.declare import NodeType, Output, Param

        class Blur(NodeType):
            name = "studio.blur"
            doc = "A studio's own node."
            params = (Param("radius", "float", 2.0, "blur radius"),)
            outputs = (Output("image", "exr", "the blurred image"),)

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
