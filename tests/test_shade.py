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
        uniform int node:typeVersion = 1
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
