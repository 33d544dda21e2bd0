"""Shading effects from the warped model (paper §9.1): diffuse, highlight and shadow passes.

"Since we have a 3-D model for each cel, we can use it to shade the texture ... the shading
can be computed from the 3-D model" (§9.1). From the warped model's data passes (its
camera-space normals and positions per pixel, ``celtex.nodes.aovs``) and a light authored in
the shot (a ``UsdLux.DistantLight`` or ``UsdLux.SphereLight``), celtex writes the passes a
compositor multiplies and adds over the textured frame:

=============================  ======================================================
channel                        value (one sample at the pixel centre, like the AOVs)
=============================  ======================================================
``diffuse.R``, ``.G``, ``.B``  light colour x intensity x 2^exposure x N·L x shadow
``specular.R``, ``.G``, ``.B`` the same x max(N·H, 0)^shininess x shadow (Blinn's highlight:
                               H halfway between the light and the eye)
``shadow``                     1 where the light reaches the surface, 0 where the warped
                               model itself stands in its way (a shadow map: the model's
                               depth seen from the light) or the surface faces away (N·L <= 0)
``A``                          the render's coverage
=============================  ======================================================

A pixel the render covers partly but whose centre misses the model takes the passes of the
nearest seen pixel centre (:func:`celtex.nodes.aovs.extend_to_coverage`, as the ST-map's
st), so a layer multiplied by them keeps its antialiased edge's colour instead of darkening
it; 0 where nothing is covered.

L points from the surface to the light: a distant light shines along its local -Z axis
(UsdLux), a sphere light from its position. The shadow map is the warped model rendered
from the light by the uv-image's rasterizer (orthographic for a distant light, perspective
from a sphere light), fitted to the model's bounding sphere; a point is lit when its depth
from the light is within ``shadow_bias`` (a fraction of that sphere's radius) of the map's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.aovs import AOV_CHANNELS, extend_to_coverage
from celtex.nodes.camera import Camera, look_at_camera
from celtex.nodes.imageio import ImageReadError, read_image, write_exr
from celtex.nodes.kinds import AOVS, MESH_OVER, SHADING
from celtex.nodes.mesh import TriMesh
from celtex.nodes.node_io import shot_camera, shot_mesh
from celtex.nodes.render import stage_with_warp
from celtex.nodes.uv_render import render_uv_image

SHADING_CHANNELS = ("diffuse.R", "diffuse.G", "diffuse.B", "specular.R", "specular.G", "specular.B", "shadow", "A")


@dataclass(frozen=True)
class Light:
    """A light in world space: ``distant`` (shining along ``direction``) or ``sphere`` (at ``position``)."""

    kind: Literal["distant", "sphere"]
    vector: np.ndarray  # distant: the unit direction the light travels; sphere: its position
    colour: np.ndarray  # (3,) colour x intensity x 2^exposure


def light_from_usd(prim, time) -> Light:
    """A ``UsdLux.DistantLight`` or ``UsdLux.SphereLight`` at a time code, in world space."""
    from pxr import UsdGeom, UsdLux

    if prim.IsA(UsdLux.DistantLight):
        kind = "distant"
    elif prim.IsA(UsdLux.SphereLight):
        kind = "sphere"
    else:
        raise BadInput(f"{prim.GetPath()} is a {prim.GetTypeName() or 'typeless prim'}: the shade node takes a "
                       "UsdLux DistantLight or SphereLight")
    to_world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(time), dtype=np.float64).T
    if kind == "distant":
        vector = to_world[:3, :3] @ np.array([0.0, 0.0, -1.0])
        vector /= np.linalg.norm(vector)
    else:
        vector = to_world[:3, 3].copy()
    lux = UsdLux.LightAPI(prim)
    colour = np.array(lux.GetColorAttr().Get(time), dtype=np.float64)
    strength = float(lux.GetIntensityAttr().Get(time)) * 2.0 ** float(lux.GetExposureAttr().Get(time))
    return Light(kind, vector, colour * strength)


def light_camera(light: Light, mesh: TriMesh, resolution: int) -> Camera:
    """The camera a shadow map is rendered through: the model's bounding sphere seen from the light."""
    centre = 0.5 * (mesh.points.min(axis=0) + mesh.points.max(axis=0))
    radius = max(float(np.linalg.norm(mesh.points - centre, axis=1).max()), 1e-9)
    if light.kind == "sphere":
        distance = max(float(np.linalg.norm(light.vector - centre)), 1.001 * radius)
        fov = 2.0 * np.degrees(np.arcsin(min(radius / distance, 0.999)))
        return look_at_camera(light.vector, centre, _up(centre - light.vector), vertical_fov_deg=fov,
                              width=resolution, height=resolution, near=max(distance - radius, 1e-3 * radius),
                              far=distance + radius)
    eye = centre - light.vector * 2.0 * radius
    right = np.cross(light.vector, _up(light.vector))
    right /= np.linalg.norm(right)
    up = np.cross(right, light.vector)
    view = np.eye(4)
    view[:3, :3] = np.stack([right, up, -light.vector])
    view[:3, 3] = -view[:3, :3] @ eye
    # orthographic (OpenGL's): the bounding sphere, 2 radii in front of the eye, fills the view;
    # camera z in [-3 radius, -radius] goes to NDC z in [1, -1]
    projection = np.diag([1.0 / radius, 1.0 / radius, -1.0 / radius, 1.0])
    projection[2, 3] = -2.0
    return Camera(world_to_camera=view, projection=projection, width=resolution, height=resolution)


def _up(direction: np.ndarray) -> np.ndarray:
    """A world up vector not parallel to ``direction``."""
    return np.array([0.0, 0.0, 1.0]) if abs(direction[1]) > 0.9 * np.linalg.norm(direction) else np.array([0.0, 1.0, 0.0])


def lit(mesh: TriMesh, light: Light, points_world: np.ndarray, *, resolution: int = 1024,
        bias: float = 0.01) -> np.ndarray:
    """Whether the light reaches each point (n, 3) of the mesh's surface (n,), by a shadow map
    of ``mesh`` seen from the light; ``bias`` is a fraction of the mesh's bounding radius."""
    camera = light_camera(light, mesh, resolution)
    depth_map = render_uv_image(mesh, camera)["Z"]
    xy, depth = camera.project(points_world)
    col = np.clip(np.floor(xy[:, 0]).astype(int), 0, resolution - 1)
    row = np.clip(np.floor(xy[:, 1]).astype(int), 0, resolution - 1)
    radius = float(np.linalg.norm(np.ptp(mesh.points, axis=0))) / 2
    return depth <= depth_map[row, col] + bias * radius


def shading_passes(aovs: dict[str, np.ndarray], camera: Camera, mesh: TriMesh, light: Light, *,
                   shininess: float = 32.0, shadow_resolution: int = 1024, shadow_bias: float = 0.01) -> np.ndarray:
    """The shading passes (H, W, 8) float32, channels :data:`SHADING_CHANNELS`, of the AOVs'
    pixels (``N.*``, ``P.*`` in camera space, ``id``, ``A``) lit by ``light``."""
    seen = aovs["id"] > 0
    out = np.zeros(seen.shape + (len(SHADING_CHANNELS),), np.float32)
    out[..., 7] = aovs["A"]
    if not seen.any():
        return out
    to_world = camera.camera_to_world
    P = np.stack([aovs[f"P.{c}"][seen] for c in "XYZ"], axis=1).astype(np.float64) @ to_world[:3, :3].T + to_world[:3, 3]
    N = np.stack([aovs[f"N.{c}"][seen] for c in "XYZ"], axis=1).astype(np.float64) @ to_world[:3, :3].T
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
    L = np.broadcast_to(-light.vector, P.shape) if light.kind == "distant" else light.vector - P
    L = L / np.maximum(np.linalg.norm(L, axis=1, keepdims=True), 1e-300)
    V = to_world[:3, 3] - P
    H = L + V / np.maximum(np.linalg.norm(V, axis=1, keepdims=True), 1e-300)
    H /= np.maximum(np.linalg.norm(H, axis=1, keepdims=True), 1e-300)
    n_dot_l = np.einsum("ij,ij->i", N, L)
    # a surface turned away from the light is in its own shadow, whatever the map says at its
    # terminator (where the map sees the same surface at a grazing angle)
    shadow = (lit(mesh, light, P, resolution=shadow_resolution, bias=shadow_bias) & (n_dot_l > 0)).astype(np.float64)
    diffuse = n_dot_l * shadow
    specular = np.maximum(np.einsum("ij,ij->i", N, H), 0.0) ** shininess * shadow
    out[seen, 0:3] = diffuse[:, None] * light.colour
    out[seen, 3:6] = specular[:, None] * light.colour
    out[seen, 6] = shadow
    out[..., :7] = extend_to_coverage(out[..., :7], seen, aovs["A"])
    return out


class ShadeNode(NodeType):
    """§9.1's shading effects: diffuse, highlight and shadow passes of the warped model under a UsdLux light."""

    name = "shade"
    version = 2  # 2: the passes reach the render's covered edge
    doc = "Diffuse, highlight and shadow passes of the warped model under a UsdLux light (§9.1)."
    inputs = (Input("aovs", AOVS, "the warped model's data passes (aovs)"),
              Input("mesh", MESH_OVER, "the warped mesh layer from warp, for the shadow map"))
    params = (
        Param("model", "prim", None, "the UsdGeom.Mesh the warp moved"),
        Param("camera", "prim", None, "the shot's UsdGeom.Camera"),
        Param("light", "prim", None, "a UsdLux DistantLight or SphereLight"),
        Param("shininess", "float", 32.0, "the highlight's exponent (Blinn): larger is tighter", range=(1.0, 10000.0)),
        Param("shadow_resolution", "int", 1024, "the shadow map's size in pixels a side", range=(16, 8192),
              animatable=False),
        Param("shadow_bias", "float", 0.01, "depth the shadow test allows, a fraction of the model's size",
              range=(0.0, 1.0)),
    )
    outputs = (Output("shading", SHADING, "diffuse.*, specular.*, shadow, A, float (schemas/files/shade.md)"),)

    @classmethod
    def validate(cls, stage, prim) -> list[str]:
        """A shade node's light must be a light it can shade with: refused at load, not per frame."""
        from pxr import UsdLux

        problems = []
        for target in prim.GetRelationship("inputs:light").GetTargets():
            light = stage.GetPrimAtPath(target)
            if light and not (light.IsA(UsdLux.DistantLight) or light.IsA(UsdLux.SphereLight)):
                problems.append(f"{prim.GetPath()}.inputs:light: {target} is a {light.GetTypeName() or 'typeless prim'}; "
                                "point it at a UsdLux DistantLight or SphereLight")
        return problems

    def compute(self, ctx) -> None:
        p = ctx.params
        (aovs_path,), (warp_layer,) = ctx.inputs["aovs"], ctx.inputs["mesh"]
        prim = ctx.stage().GetPrimAtPath(p["light"])
        if not prim:
            raise BadInput(f"inputs:light names {p['light']}, which does not exist")
        light = light_from_usd(prim, ctx.frame)
        mesh = shot_mesh(ctx, p["model"], stage=stage_with_warp(ctx.stage(), warp_layer))
        try:
            image = read_image(aovs_path)
            aovs = {name: image.channel(name) for name in AOV_CHANNELS}
        except (ImageReadError, ValueError) as exc:
            raise BadInput(f"cannot read the AOVs: {exc}", file=str(aovs_path)) from None
        passes = shading_passes(aovs, shot_camera(ctx, p["camera"]), mesh, light, shininess=p["shininess"],
                                shadow_resolution=p["shadow_resolution"], shadow_bias=p["shadow_bias"])
        write_exr(ctx.output("shading"), passes, SHADING_CHANNELS, attributes={"oiio:ColorSpace": "ACEScg"})
