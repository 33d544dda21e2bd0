"""§9.1's shading passes (nodes/shade.py) against what a sphere and its shadow on the ground
give analytically, and the UsdLux lights they read."""

import numpy as np
from pxr import Gf, Usd, UsdLux

from celtex.nodes.aovs import AOV_CHANNELS, data_passes
from celtex.nodes.camera import look_at_camera
from celtex.nodes.mesh import TriMesh, grid_patch, uv_sphere
from celtex.nodes.shade import SHADING_CHANNELS, Light, light_from_usd, shading_passes

CAMERA = look_at_camera((0.0, 1.5, 5.0), (0.0, -0.4, 0.0), vertical_fov_deg=45, width=200, height=160)
DOWN_AND_LEFT = np.array([-0.3, -1.0, -0.2]) / np.linalg.norm([-0.3, -1.0, -0.2])


def passes_of(mesh, light, **options):
    aovs = data_passes(mesh, CAMERA, np.ones((CAMERA.height, CAMERA.width), np.float32))
    aovs = {name: aovs[..., k] for k, name in enumerate(AOV_CHANNELS)}
    out = shading_passes(aovs, CAMERA, mesh, light, **options)
    world = np.stack([aovs[f"P.{c}"] for c in "XYZ"], axis=-1) @ CAMERA.camera_to_world[:3, :3].T + CAMERA.camera_to_world[:3, 3]
    return {name: out[..., k] for k, name in enumerate(SHADING_CHANNELS)}, aovs["id"] > 0, world


def test_a_sphere_under_a_distant_light_is_lit_by_its_cosine_and_shades_its_far_side():
    ball = uv_sphere(1.0, 64, 32)
    shading, seen, world = passes_of(ball, Light("distant", DOWN_AND_LEFT, np.array([1.0, 0.5, 0.25])))
    cosine = (world[seen] / np.linalg.norm(world[seen], axis=1, keepdims=True)) @ -DOWN_AND_LEFT
    lit_side, far_side = cosine > 0.05, cosine < -0.05
    # measured: |diffuse.R - cos| 0.00079 mean, 0.0051 at most on the lit side (normals
    # interpolated over 64 x 32 facets)
    error = np.abs(shading["diffuse.R"][seen][lit_side] - cosine[lit_side])
    assert error.mean() < 0.002 and error.max() < 0.01, (error.mean(), error.max())
    assert np.allclose(shading["diffuse.G"][seen], 0.5 * shading["diffuse.R"][seen], atol=1e-6)
    # the far side is in the sphere's own shadow: all of it, and none of the lit side
    assert shading["shadow"][seen][far_side].max() == 0 and shading["shadow"][seen][lit_side].min() == 1
    # the highlight peaks where N is halfway between the light and the eye: measured 0.998
    assert shading["specular.R"][seen][far_side].max() == 0 and shading["specular.R"].max() > 0.95


def test_the_passes_reach_the_covered_edge_and_are_zero_outside_it():
    from scipy.ndimage import binary_dilation, distance_transform_edt

    ball = uv_sphere(1.0, 64, 32)
    seen = data_passes(ball, CAMERA, np.ones((CAMERA.height, CAMERA.width), np.float32))[..., AOV_CHANNELS.index("id")] > 0
    coverage = np.where(seen, 1.0, 0.5 * binary_dilation(seen, iterations=2)).astype(np.float32)
    aovs = data_passes(ball, CAMERA, coverage)
    out = shading_passes({name: aovs[..., k] for k, name in enumerate(AOV_CHANNELS)}, CAMERA, ball,
                         Light("distant", DOWN_AND_LEFT, np.ones(3)))
    edge = (coverage > 0) & ~seen
    _, (rows, cols) = distance_transform_edt(~seen, return_indices=True)
    assert edge.sum() > 200
    assert np.array_equal(out[edge, :7], out[rows[edge], cols[edge], :7])  # the nearest seen centre's
    assert out[edge, 0].max() > 0.5 and np.all(out[coverage == 0, :7] == 0)
    assert np.array_equal(out[..., 7], coverage)


def ball_over_the_ground() -> TriMesh:
    ball, ground = uv_sphere(0.5, 48, 24), grid_patch(6.0, 6.0, 12, 12)
    ground_points = np.column_stack([ground.points[:, 0], np.full(len(ground.points), -1.5), -ground.points[:, 1]])
    n, faces, sources = len(ball.points), ball.face_index.max() + 1, ball.n_source_points
    return TriMesh(np.vstack([ball.points, ground_points]), np.vstack([ball.triangles, ground.triangles + n]),
                   np.vstack([ball.st, ground.st]), np.concatenate([ball.face_index, ground.face_index + faces]),
                   np.concatenate([ball.source_point, ground.source_point + sources]))


def test_a_ball_casts_a_disc_of_shadow_on_the_ground_below_it():
    straight_down = np.array([0.0, -1.0, 0.0])
    shading, seen, world = passes_of(ball_over_the_ground(), Light("distant", straight_down, np.ones(3)),
                                     shadow_resolution=1024)
    on_ground = seen & (np.abs(world[..., 1] + 1.5) < 1e-3)
    from_axis = np.hypot(world[..., 0], world[..., 2])[on_ground]
    shadow = shading["shadow"][on_ground]
    # the shadow of a sphere of radius 0.5 straight down is a disc of radius 0.5; measured: its
    # rim between 0.4994 and 0.5003 from the axis (a shadow-map texel is 0.004)
    assert shadow[from_axis < 0.49].max() == 0 and shadow[from_axis > 0.51].min() == 1
    assert (from_axis < 0.49).sum() > 200 and (from_axis > 0.51).sum() > 5000


def test_lights_are_read_from_usd_in_world_space():
    stage = Usd.Stage.CreateInMemory()
    sun = UsdLux.DistantLight.Define(stage, "/Sun")
    sun.AddRotateXOp().Set(-90.0)  # its -Z turned to point straight down
    sun.CreateIntensityAttr(2.0)
    sun.CreateExposureAttr(1.0)
    sun.CreateColorAttr(Gf.Vec3f(1.0, 0.5, 0.25))
    lamp = UsdLux.SphereLight.Define(stage, "/Lamp")
    lamp.AddTranslateOp().Set(Gf.Vec3d(1.0, 2.0, 3.0))
    light = light_from_usd(sun.GetPrim(), Usd.TimeCode.Default())
    assert light.kind == "distant" and np.allclose(light.vector, [0, -1, 0], atol=1e-9)
    assert np.allclose(light.colour, [4.0, 2.0, 1.0])  # 2 x 2^1 x colour
    light = light_from_usd(lamp.GetPrim(), Usd.TimeCode.Default())
    assert light.kind == "sphere" and np.allclose(light.vector, [1, 2, 3]) and np.allclose(light.colour, 1.0)


SHADE_LAYER = """#usda 1.0
(
    defaultPrim = "Sun"
    metersPerUnit = 0.01
    upAxis = "Y"
)

def DistantLight "Sun"
{
    float inputs:intensity = 1.5
    float xformOp:rotateX = -60
    uniform token[] xformOpOrder = ["xformOp:rotateX"]
}

over "Graph"
{
    def CeltexShade "Shade"
    {
        uniform token node:type = "shade"
        uniform int node:typeVersion = 2
        token inputs:aovs.connect = </Graph/Aovs.outputs:aovs>
        token inputs:mesh.connect = </Graph/Warp.outputs:mesh>
        rel inputs:model = </Model/Mesh>
        rel inputs:camera = </Camera>
        rel inputs:light = </Sun>
        token outputs:shading
    }
}
"""


def add_shading(shot) -> None:
    """Light a shot copy with a distant light and deliver its shading passes, as a user would:
    a layer with the light and a Shade node, sublayered first, and an output."""
    from pxr import Sdf
    from sample_shots import add_output

    (shot.parent / "shade.usda").write_text(SHADE_LAYER)
    layer = Sdf.Layer.FindOrOpen(str(shot))
    layer.subLayerPaths.insert(0, "./shade.usda")
    layer.Save()
    add_output(shot, "Shading", "/Graph/Shade.outputs:shading", "render/shading.####.exr")


def test_a_lit_shot_delivers_its_shading_passes(tmp_path):
    from sample_shots import copy_sample_shot

    from celtex.graph.cli import main
    from celtex.nodes.imageio import read_image

    shot = copy_sample_shot("ball", tmp_path)
    add_shading(shot)
    assert main(["render", str(shot), "--frames", "4", "--quiet"]) == 0
    shading = read_image(shot.parent / "render" / "shading.0004.exr")
    assert sorted(shading.channels) == sorted(SHADING_CHANNELS)
    lit, seen = shading.channel("shadow") > 0, shading.channel("A") > 0.999
    # measured: 70 % of the ball's pixels lit from above, diffuse up to 1.49991 (the intensity 1.5)
    assert 0.3 < lit[seen].mean() < 0.9 and 1.2 < shading.channel("diffuse.R").max() <= 1.5 + 1e-6


def test_a_shade_node_whose_light_is_not_a_light_is_an_invalid_shot(tmp_path, capsys):
    from sample_shots import copy_sample_shot

    from celtex.graph.cli import main

    shot = copy_sample_shot("ball", tmp_path)
    add_shading(shot)
    (shot.parent / "shade.usda").write_text(SHADE_LAYER.replace("rel inputs:light = </Sun>", "rel inputs:light = </Camera>"))
    assert main(["render", str(shot), "--frames", "4", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "/Graph/Shade" in err and "inputs:light" in err and "DistantLight or SphereLight" in err, err
    assert not (shot.parent / ".celtex").exists()


def test_a_sphere_light_above_the_ball_casts_the_disc_its_tangent_cone_cuts_from_the_ground():
    # the light 20 above the ball's centre: the cone of rays grazing the ball (half-angle
    # asin(0.5 / 20)) meets the ground, 21.5 below the light, in a disc of radius 0.5377
    shading, seen, world = passes_of(ball_over_the_ground(), Light("sphere", np.array([0.0, 20.0, 0.0]), np.ones(3)))
    on_ground = seen & (np.abs(world[..., 1] + 1.5) < 1e-3)
    from_axis = np.hypot(world[..., 0], world[..., 2])[on_ground]
    shadow = shading["shadow"][on_ground]
    rim = 21.5 * np.tan(np.arcsin(0.5 / 20.0))  # measured: its rim between 0.5353 and 0.5403
    assert shadow[from_axis < rim - 0.02].max() == 0 and shadow[from_axis > rim + 0.02].min() == 1


def shade_the_composite(shot, mode: str, *, connected: bool = True) -> None:
    """Set the lit ball's composite (add_shading first) to ``inputs:shade = mode``, fed the Shade
    node's passes (or, ``connected=False``, nothing), in its shade layer."""
    layer = shot.parent / "shade.usda"
    wire = "        token inputs:shading.connect = [</Graph/Shade.outputs:shading>]\n" if connected else ""
    over = f'''    over "Composite"
    {{
{wire}        uniform token inputs:shade = "{mode}"
    }}
}}
'''
    layer.write_text(SHADE_LAYER.rstrip()[:-1] + over)


def test_the_ball_composited_lit_is_its_unlit_frame_times_ambient_plus_the_light_on_its_normals(tmp_path):
    """Independent of the shade node: the sun's direction from its rotateX alone, N·L from the
    AOVs' normals. Lit and shadowed pixels of the frame relate to the unlit frame as
    0.2 + 1.5 max(N·L, 0) says (ambient 0.2, intensity 1.5); alpha is kept. The unlit mode,
    shading connected or not, gives the frame of a composite without it, byte for byte."""
    from scipy.ndimage import binary_erosion
    from sample_shots import add_output, copy_sample_shot

    from celtex.graph.cli import main
    from celtex.nodes.imageio import read_image

    shot = copy_sample_shot("ball", tmp_path)
    add_shading(shot)
    add_output(shot, "Aovs", "/Graph/Aovs.outputs:aovs", "render/aovs.####.exr")
    frame = shot.parent / "render" / "ball.0004.exr"
    frames = {}
    for name, mode, connected in (("lit", "diffuse", True), ("unlit", "none", True), ("plain", "none", False)):
        shade_the_composite(shot, mode, connected=connected)
        assert main(["render", str(shot), "--frames", "4", "--quiet", "--no-sheets"]) == 0
        frames[name] = frame.read_bytes()
    assert frames["unlit"] == frames["plain"]  # the frame EXR, header and pixels
    layer = shot.parent / "shade.usda"
    layer.write_text(SHADE_LAYER)  # no composite opinion at all: the standard graph's composite
    assert main(["render", str(shot), "--frames", "4", "--quiet", "--no-sheets"]) == 0
    assert frame.read_bytes() == frames["plain"]

    shade_the_composite(shot, "diffuse")
    assert main(["render", str(shot), "--frames", "4", "--quiet", "--no-sheets"]) == 0
    lit = read_image(frame).pixels
    frame.write_bytes(frames["plain"])
    unlit = read_image(frame).pixels
    aovs = read_image(shot.parent / "render" / "aovs.0004.exr")
    inside = binary_erosion(aovs.channel("id") > 0, iterations=4)  # inside the outline's ink
    normal = np.stack([aovs.channel(f"N.{c}") for c in "XYZ"], axis=-1)
    turn = np.radians(-60.0)  # the sun's rotateX turns its -Z to (0, sin, -cos): towards it, the opposite
    n_dot_l = normal @ np.array([0.0, -np.sin(turn), np.cos(turn)])
    want = 0.2 + 1.5 * np.maximum(n_dot_l, 0.0)
    # away from the terminator, where the shadow map darkens a few pixels of N·L up to 0.07
    usable = (inside & (np.abs(n_dot_l) > 0.1))[..., None] & (unlit[..., :3] > 0.05)
    ratio = lit[..., :3] / np.where(unlit[..., :3] > 0, unlit[..., :3], 1.0)
    error = np.abs(ratio - want[..., None])[usable]
    assert usable.sum() > 5000 and error.max() < 1e-5, error.max()  # measured 2.6e-7
    shadowed = usable & (n_dot_l < 0)[..., None]
    assert shadowed.sum() > 1000 and np.abs(ratio[shadowed] - 0.2).max() < 1e-5  # ambient alone
    assert np.array_equal(lit[..., 3], unlit[..., 3])


def test_a_composite_asking_for_shading_without_a_light_is_an_invalid_shot(tmp_path, capsys):
    from sample_shots import copy_sample_shot

    from celtex.graph.cli import main

    shot = copy_sample_shot("ball", tmp_path)
    add_shading(shot)
    shade_the_composite(shot, "diffuse+specular", connected=False)
    capsys.readouterr()
    assert main(["render", str(shot), "--frames", "4", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert ("/Graph/Composite.inputs:shading: inputs:shade = 'diffuse+specular' lights the layers, but nothing is "
            "connected here: the shot needs a UsdLux light and a shade node") in err, err
    layer = shot.parent / "shade.usda"  # two passes, from a second shade node, for one layer
    shade = SHADE_LAYER[SHADE_LAYER.index("    def CeltexShade"):SHADE_LAYER.rindex("}")]
    text = layer.read_text().replace("uniform token inputs:shade", "token inputs:shading.connect = "
                                     "[</Graph/Shade.outputs:shading>, </Graph/Shade2.outputs:shading>]\n"
                                     "        uniform token inputs:shade")
    layer.write_text(text.replace("    over \"Composite\"", shade.replace('"Shade"', '"Shade2"') + "    over \"Composite\""))
    assert main(["render", str(shot), "--frames", "4", "--quiet"]) == 2
    assert "/Graph/Composite.inputs:shading: 2 connections for the 1 of inputs:layers" in capsys.readouterr().err
    assert not (shot.parent / ".celtex").exists()
