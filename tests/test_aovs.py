"""The warped model's AOVs (nodes/aovs.py) on a sphere, whose normals and positions are known
analytically, and delivered by a shot as named EXR layers (issue 16)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
from sample_shots import add_output, copy_sample_shot

from celtex.graph.cli import main
from celtex.nodes.aovs import AOV_CHANNELS, data_passes, vertex_normals
from celtex.nodes.camera import look_at_camera
from celtex.nodes.imageio import read_image
from celtex.nodes.mesh import uv_sphere
from celtex.nodes.render import TexturedMesh, render_textured

CAMERA = look_at_camera((0.4, 0.5, 3.2), (0.3, -0.2, 0.1), vertical_fov_deg=40, width=160, height=120)
CENTRE = np.array([0.3, -0.2, 0.1])


def test_a_sphere_s_vertex_normals_are_its_radii_seam_and_poles_included():
    ball = uv_sphere(1.0, 48, 24)
    normals = vertex_normals(ball)
    radial = ball.points / np.linalg.norm(ball.points, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", normals, radial), -1, 1)))
    pole = np.abs(radial[:, 1]) > 1 - 1e-9
    # measured: 0° at the poles (their ring of coincident points is one point) and on the
    # equator, 1.27° at most on the rings next to the poles (a quad split in two triangles is
    # not symmetric), 0.31° mean
    assert angle[pole].max() < 1e-6 and angle.max() < 2.0 and angle.mean() < 0.5, (angle.max(), angle.mean())
    # the seam's two copies of each point have one normal
    _, first = np.unique(ball.source_point, return_index=True)
    assert np.allclose(normals, normals[first][ball.source_point], atol=1e-12)


def test_normals_and_positions_are_the_sphere_s_in_camera_space():
    ball = uv_sphere(1.0, 64, 32)
    ball = type(ball)(ball.points + CENTRE, ball.triangles, ball.st, ball.face_index, ball.source_point, True)
    alpha = render_textured(TexturedMesh(ball, np.ones((4, 4, 3), np.float32)), CAMERA)[0][..., 3]
    passes = data_passes(ball, CAMERA, alpha, layer_id=7)
    channel = {name: passes[..., k] for k, name in enumerate(AOV_CHANNELS)}
    seen = channel["id"] > 0
    assert set(np.unique(channel["id"])) == {0.0, 7.0} and 0.2 < seen.mean() < 0.8
    N = np.stack([channel["N.X"], channel["N.Y"], channel["N.Z"]], axis=-1)[seen]
    P = np.stack([channel["P.X"], channel["P.Y"], channel["P.Z"]], axis=-1)[seen]
    centre = CAMERA.to_camera_space(CENTRE[None])[0]
    radial = (P - centre) / np.linalg.norm(P - centre, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", N, radial), -1, 1)))
    # measured: 0.068° mean, 0.84° at most (normals interpolated over 64 x 32 facets); points
    # 0.9976-0.99997 from the centre (the facets' chords); N.Z 0.30 at least (every pixel sees
    # the front); |P.Z + Z| 1.8e-5 at most (float32 at a depth of about 3)
    assert angle.mean() < 0.15 and angle.max() < 1.5, (angle.mean(), angle.max())
    assert np.abs(np.linalg.norm(P - centre, axis=1) - 1.0).max() < 0.004
    assert np.all(N[:, 2] > 0.2)
    assert np.allclose(P[:, 2], -channel["Z"][seen], atol=1e-4) and np.all(channel["Z"][~seen] == np.inf)
    assert np.array_equal(channel["A"], alpha) and not N[:, 0].std() < 0.1


def test_a_shot_delivers_its_aovs_as_named_layers(tmp_path):
    shot = copy_sample_shot("ball", tmp_path)
    add_output(shot, "Aovs", "/Graph/Aovs.outputs:aovs", "render/ball_aovs.####.exr")
    assert main(["render", str(shot), "--frames", "2", "--quiet"]) == 0
    path = shot.parent / "render" / "ball_aovs.0002.exr"
    aovs = read_image(path)
    assert sorted(aovs.channels) == sorted(AOV_CHANNELS) and aovs.colourspace == "data"
    seen = aovs.channel("id") > 0
    N = np.stack([aovs.channel(f"N.{c}") for c in "XYZ"], axis=-1)[seen]
    assert seen.sum() > 4000 and np.allclose(np.linalg.norm(N, axis=1), 1.0, atol=1e-5)
    oiiotool = Path(sys.executable).with_name("oiiotool")  # installed with OpenImageIO's wheel
    info = subprocess.run([str(oiiotool), "--info", "-v", str(path)], capture_output=True, text=True)
    assert info.returncode == 0, info.stderr
    listed = next(line for line in info.stdout.splitlines() if "channel list:" in line)
    assert sorted(listed.split(":", 1)[1].replace(" ", "").split(",")) == sorted(AOV_CHANNELS), listed
