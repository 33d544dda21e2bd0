"""The textured render of the warped model (paper §3e, §7): premultiplied RGBA and depth.

After the warp, "the computer warps the 3-D model to match the shape of the line art, and
then renders the model" (§3, step e); the render is then composited under the line art
(step f). Semi-transparent parts use "a hand-painted matte embedded in the texture of the
model" (§7, the fish's fins). celtex renders each mesh z-buffered from the shot camera with
its texture mipmapped and filtered trilinearly (anisotropically where the driver allows),
supersamples s x s per pixel and box-filters down, so edges are antialiased while depth
stays a data pass (DESIGN.md: beauty images are premultiplied RGBA).

Texture convention (USD / UsdPreviewSurface): st (0, 0) is the texture image's bottom-left
corner, image row 0 is its top row.

The texture is sampled as its file says (:func:`texture_colourspace`): converted from the
colour space the file declares (OpenImageIO's ``oiio:ColorSpace``), an untagged 8- or 16-bit
file read as sRGB and an untagged float file as scene-linear, so a float texture of data
values (tagged ``data``/``Raw``) renders its values unchanged. Outside [0, 1] each axis wraps
as ``UsdUVTexture``'s ``wrapS``/``wrapT`` do (:data:`WRAPS`): by default repeat along a
direction the model says is periodic (``celtex:periodicU``/``V``) and clamp otherwise, so a
patch's border texels are never blended with the opposite border's.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from typing import Literal

import numpy as np

from celtex.graph.declare import Input, NodeType, Output, Param
from celtex.graph.errors import BadInput
from celtex.nodes.camera import Camera
from celtex.nodes.colour import OCIO_CONFIG, SCENE_LINEAR, ColourError, to_scene_linear
from celtex.nodes.gl import camera_space_points, check_target_size, gl_context, owned, projection_uniform, read_attachment
from celtex.nodes.imageio import Image, ImageReadError, read_image, write_exr
from celtex.nodes.kinds import BEAUTY, MESH_OVER
from celtex.nodes.mesh import TriMesh
from celtex.nodes.node_io import shot_camera, shot_mesh

_VERTEX_SHADER = """
#version 330
uniform mat4 projection;
in vec3 in_camera;
in vec2 in_st;
out vec2 st;
out float depth;
void main() {
    gl_Position = projection * vec4(in_camera, 1.0);
    st = in_st;
    depth = -in_camera.z;
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform sampler2D premultiplied_texture;
uniform vec2 mirror;  // 1 on an axis that wraps "mirror" (the sampler clamps that axis)
in vec2 st;
in float depth;
layout(location = 0) out vec4 out_rgba;
layout(location = 1) out float out_depth;
void main() {
    // mirror: fold st into [0, 1] (period 2); the footprint turns with each fold
    vec2 folded = mod(st, 2.0);
    vec2 flip = mix(vec2(1.0), 2.0 * step(folded, vec2(1.0)) - 1.0, mirror);
    vec2 coord = mix(st, min(folded, 2.0 - folded), mirror);
    out_rgba = textureGrad(premultiplied_texture, coord, dFdx(st) * flip, dFdy(st) * flip);
    out_depth = depth;  // > 0 in front of the camera: 0 marks an uncovered sample
}
"""

# The box filter, on the GPU: one fragment per image pixel averages its s x s samples'
# premultiplied colour and takes the nearest covered sample's depth (a data pass: never
# averaged across a silhouette). Reading back only the filtered pixels instead of s^2 times
# as many samples, and filtering them in numpy, was most of a 2K render's time.
_RESOLVE_VERTEX_SHADER = """
#version 330
void main() {  // one triangle that covers the viewport
    vec2 corner = vec2(float((gl_VertexID & 1) << 2), float((gl_VertexID & 2) << 1)) - 1.0;
    gl_Position = vec4(corner, 0.0, 1.0);
}
"""

_RESOLVE_FRAGMENT_SHADER = """
#version 330
uniform sampler2D sample_rgba;
uniform sampler2D sample_depth;
uniform int s;
layout(location = 0) out vec4 out_rgba;
layout(location = 1) out float out_depth;
void main() {
    ivec2 first = ivec2(gl_FragCoord.xy) * s;
    vec4 total = vec4(0.0);
    float nearest = 0.0;  // 0: no covered sample yet
    for (int j = 0; j < s; ++j) {
        for (int i = 0; i < s; ++i) {
            total += texelFetch(sample_rgba, first + ivec2(i, j), 0);
            float d = texelFetch(sample_depth, first + ivec2(i, j), 0).r;
            if (d > 0.0 && (nearest == 0.0 || d < nearest)) nearest = d;
        }
    }
    out_rgba = total / float(s * s);
    out_depth = nearest;
}
"""

#: How a texture axis wraps outside [0, 1], as ``UsdUVTexture``'s ``wrapS``/``wrapT``:
#: ``repeat`` tiles it, ``clamp`` repeats the edge texels, ``mirror`` tiles it reflected
#: every other time, ``black`` is transparent black (premultiplied (0, 0, 0, 0)) outside.
Wrap = Literal["repeat", "clamp", "mirror", "black"]
WRAPS: tuple[Wrap, ...] = ("repeat", "clamp", "mirror", "black")


@dataclass(frozen=True, eq=False)
class TexturedMesh:
    """A mesh with its texture and optional matte, as :func:`render_textured` draws it.

    Attributes
    ----------
    mesh : TriMesh
        The (warped) mesh in world space.
    texture : (h, w, 3) or (h, w, 4) float32
        Scene-linear colour, already converted by the caller; straight (not premultiplied)
        colour, a 4th channel being a straight alpha. Row 0 is the image's top: st (0, 0)
        samples its bottom-left corner.
    matte : (h, w) float, optional
        Opacity in [0, 1] on the texture's pixels (§7's hand-painted matte); multiplies the
        texture's own alpha.
    wrap_u, wrap_v : {"repeat", "clamp", "mirror", "black"}
        How the texture (and matte) wrap outside [0, 1] in u and in v (:data:`WRAPS`, as
        UsdUVTexture ``wrapS``/``wrapT``); the node repeats where the mesh is periodic
        (:func:`auto_wrap`).
    """

    mesh: TriMesh
    texture: np.ndarray
    matte: np.ndarray | None = None
    wrap_u: Wrap = "clamp"
    wrap_v: Wrap = "clamp"

    def __post_init__(self) -> None:
        for axis, wrap in (("wrap_u", self.wrap_u), ("wrap_v", self.wrap_v)):
            if wrap not in WRAPS:
                raise ValueError(f"{axis} must be one of {', '.join(WRAPS)}, got {wrap!r}")

    def premultiplied(self) -> np.ndarray:
        """The texture as premultiplied RGBA float32 (h, w, 4), checked.

        Premultiplying before mipmapping keeps transparent texels' colour from bleeding
        into the filtered colour at matte edges.

        Raises
        ------
        ValueError
            For a bad shape, non-finite values or opacity outside [0, 1].
        """
        texture = np.asarray(self.texture, dtype=np.float32)
        if texture.ndim != 3 or texture.shape[2] not in (3, 4) or 0 in texture.shape[:2]:
            raise ValueError(f"texture must be (h, w, 3) or (h, w, 4), got shape {texture.shape}")
        if not np.all(np.isfinite(texture)):
            raise ValueError(f"texture holds {np.count_nonzero(~np.isfinite(texture))} non-finite values")
        alpha = texture[..., 3] if texture.shape[2] == 4 else np.ones(texture.shape[:2], np.float32)
        if self.matte is not None:
            matte = np.asarray(self.matte, dtype=np.float32)
            if matte.shape != texture.shape[:2]:
                raise ValueError(f"matte must be (h, w) = {texture.shape[:2]} like the texture, got shape {matte.shape}")
            alpha = alpha * matte
        if not np.all((alpha >= 0.0) & (alpha <= 1.0)):  # also refuses NaN
            raise ValueError("texture alpha and matte must lie in [0, 1]")
        return np.concatenate([texture[..., :3] * alpha[..., None], alpha[..., None]], axis=2)


def render_textured(
    meshes_with_textures: TexturedMesh | Sequence[TexturedMesh],
    camera: Camera,
    *,
    supersample: int = 4,
    max_anisotropy: float = 16.0,
    max_band_samples: int = 1 << 24,
) -> tuple[np.ndarray, np.ndarray]:
    """Render textured meshes z-buffered from ``camera``, antialiased by supersampling.

    Each image pixel is sampled at the centres of an s x s grid of sub-pixels; a sample
    takes the nearest surface's premultiplied texture colour (trilinear mipmapping, with up
    to ``max_anisotropy`` anisotropic filtering), and the pixel is the box-filtered mean of
    its samples: premultiplied colour and coverage are averaged, so a pixel half covered by
    an opaque surface has alpha 0.5. Transparent surfaces do not blend with what lies
    behind them in the same call (the nearest surface wins the z-buffer): render separate
    transparent layers separately and composite them, as §7 does for the fish's fins.

    Parameters
    ----------
    meshes_with_textures : TexturedMesh or sequence of TexturedMesh
    camera : Camera
        The shot camera; the result is ``camera.height`` x ``camera.width``.
    supersample : int
        s, the number of samples per pixel along each axis (s = 1: one sample at the centre).
    max_anisotropy : float
        Upper bound on anisotropic filtering (1 turns it off); capped at the driver's limit.
    max_band_samples : int
        The image is rendered in horizontal bands of at most this many samples (at least
        one pixel row each), each through its own slice of the camera frustum, so memory
        stays bounded (16 Mi samples: about 400 MB of targets) whatever the resolution and
        ``supersample``; the result does not depend on it.

    Returns
    -------
    rgba : (H, W, 4) float32
        Premultiplied colour and alpha, image space (row 0 at the top), 0 where empty.
    depth : (H, W) float32
        Camera depth of the nearest covered sample in each pixel, +inf where none is.

    Raises
    ------
    ValueError
        For a bad texture or matte, ``supersample`` < 1, or an image too large.
    """
    layers = [meshes_with_textures] if isinstance(meshes_with_textures, TexturedMesh) else list(meshes_with_textures)
    if int(supersample) != supersample or supersample < 1:
        raise ValueError(f"supersample must be an integer >= 1, got {supersample!r}")
    if max_anisotropy < 1.0:
        raise ValueError(f"max_anisotropy must be >= 1, got {max_anisotropy}")
    s = int(supersample)
    width, height = camera.width, camera.height
    band_rows = int(np.clip(max_band_samples // (width * s * s), 1, height))
    check_target_size(width * s, band_rows * s)
    textures = [layer.premultiplied() for layer in layers]

    ctx = gl_context()
    rgba = np.zeros((height, width, 4), np.float32)
    depth = np.full((height, width), np.inf, np.float32)
    with ExitStack() as resources:
        own = functools.partial(owned, resources)
        program = _program()
        program["premultiplied_texture"].value = 0
        anisotropy = float(min(max_anisotropy, ctx.max_anisotropy))
        draws = []
        for layer, premultiplied in zip(layers, textures):
            mesh = layer.mesh
            if not len(mesh.triangles):
                continue
            h, w = premultiplied.shape[:2]
            texture = own(ctx.texture((w, h), 4, np.ascontiguousarray(premultiplied[::-1]).tobytes(), dtype="f4"))
            texture.build_mipmaps()
            sampler = own(ctx.sampler(filter=(ctx.LINEAR_MIPMAP_LINEAR, ctx.LINEAR), anisotropy=anisotropy,
                                      texture=texture))
            wraps = (layer.wrap_u, layer.wrap_v)
            if "black" in wraps:  # moderngl: a border colour clamps every axis to the border ...
                sampler.border_color = (0.0, 0.0, 0.0, 0.0)
            for axis, wrap in zip(("repeat_x", "repeat_y"), wraps):
                if wrap != "black":  # ... and then each other axis is set on its own
                    setattr(sampler, axis, wrap == "repeat")  # mirror: folded in the shader, clamped here
            mirror = tuple(float(wrap == "mirror") for wrap in wraps)
            vertices = np.column_stack([camera_space_points(camera, mesh.points), mesh.st]).astype(np.float32)
            vbo = own(ctx.buffer(vertices.tobytes()))
            ibo = own(ctx.buffer(mesh.triangles.astype(np.int32).tobytes()))
            vao = own(ctx.vertex_array(program, [(vbo, "3f 2f", "in_camera", "in_st")], ibo, index_element_size=4))
            draws.append((sampler, mirror, vao))

        target_size = (width * s, band_rows * s)
        colour_target = own(ctx.texture(target_size, 4, dtype="f4"))
        depth_value_target = own(ctx.texture(target_size, 1, dtype="f4"))
        depth_target = own(ctx.depth_texture(target_size))
        framebuffer = own(ctx.framebuffer([colour_target, depth_value_target], depth_target))
        resolve = _resolve_program()
        resolved_size = (width, band_rows)
        resolved = own(ctx.framebuffer([own(ctx.texture(resolved_size, 4, dtype="f4")),
                                        own(ctx.texture(resolved_size, 1, dtype="f4"))]))
        resolve_vao = own(ctx.vertex_array(resolve, []))
        # units 1 and 2: unit 0 keeps the last texture sampler bound, whose mipmap filter would
        # make the unmipmapped sample targets incomplete (texelFetch would read 0)
        resolve["sample_rgba"].value, resolve["sample_depth"].value, resolve["s"].value = 1, 2, s
        ctx.disable(ctx.CULL_FACE | ctx.BLEND)
        ctx.depth_func = "<"
        for row0 in range(0, height, band_rows):
            rows = min(band_rows, height - row0)
            framebuffer.use()
            framebuffer.viewport = (0, 0, *target_size)
            ctx.enable(ctx.DEPTH_TEST)
            framebuffer.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            program["projection"].write(projection_uniform(camera, rows=(row0, row0 + band_rows)))
            for sampler, mirror, vao in draws:
                sampler.use(location=0)
                program["mirror"].value = mirror
                vao.render()
            resolved.use()
            resolved.viewport = (0, 0, *resolved_size)
            ctx.disable(ctx.DEPTH_TEST)
            colour_target.use(location=1)
            depth_value_target.use(location=2)
            resolve_vao.render(vertices=3)
            band = slice(row0, row0 + rows)
            rgba[band] = read_attachment(resolved, 0, 4)[:rows]
            band_depth = read_attachment(resolved, 1, 1)[:rows, :, 0]
            depth[band] = np.where(band_depth > 0.0, band_depth, np.float32(np.inf))
    return rgba, depth


@functools.cache
def _program():
    """The textured-render shader program, compiled once in the process's (cached) context."""
    return gl_context().program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)


@functools.cache
def _resolve_program():
    """The box filter's shader program (:data:`_RESOLVE_FRAGMENT_SHADER`), compiled once."""
    return gl_context().program(vertex_shader=_RESOLVE_VERTEX_SHADER, fragment_shader=_RESOLVE_FRAGMENT_SHADER)


#: ``oiio:ColorSpace`` names that older OpenImageIO releases wrote and the OCIO config does
#: not know, with the colour space each meant.
_LEGACY_COLOURSPACES = {"srgb": "sRGB Encoded Rec.709 (sRGB)", "linear": "Linear Rec.709 (sRGB)"}


def texture_colourspace(image: Image, requested: str = "auto") -> str:
    """The colour space to convert a texture from: ``requested`` unless it is ``"auto"``.

    ``"auto"`` takes what the file says: its ``oiio:ColorSpace`` (an OCIO colour space,
    alias or role, ``data``/``Raw`` for values that are no colour, or an older OpenImageIO
    name, ``sRGB`` and ``linear``); an untagged integer file (8 or 16 bits) is sRGB, the
    encoding 8-bit paint comes in, and an untagged float file is scene-linear ACEScg
    (DESIGN.md: EXR data are scene-linear).
    """
    if requested != "auto":
        return requested
    if image.colourspace:
        return _LEGACY_COLOURSPACES.get(image.colourspace.lower(), image.colourspace)
    return SCENE_LINEAR if image.pixel_type in ("half", "float", "double") else "sRGB Encoded Rec.709 (sRGB)"


def auto_wrap(periodic: bool) -> Wrap:
    """The default wrap of a texture axis: repeat where the mesh is periodic, else clamp."""
    return "repeat" if periodic else "clamp"


def _read_texture(path: str, what: str) -> Image:
    try:
        return read_image(path)
    except ImageReadError as exc:
        raise BadInput(f"cannot read the {what}: {exc.message}", file=path) from None


def read_colour_image(path: str, requested: str, what: str, param: str) -> tuple[Image, np.ndarray]:
    """An image file and its colour as scene-linear ACEScg RGB (h, w, 3) float32, converted from
    :func:`texture_colourspace` (``requested``: ``auto`` or a colour space name, the node's
    ``param``); a file that cannot be read, of 2 or more than 4 channels, or whose colour
    space the config does not know is a BadInput naming it. A grey file gives grey RGB."""
    image = _read_texture(path, what)
    pixels = image.pixels
    if pixels.shape[2] not in (1, 3, 4):
        raise BadInput(f"a {what} has 1, 3 or 4 channels, this one {pixels.shape[2]}", file=path)
    rgb = np.repeat(pixels[..., :1], 3, axis=2) if pixels.shape[2] == 1 else pixels[..., :3]
    colourspace = texture_colourspace(image, requested)
    try:
        return image, to_scene_linear(rgb, colourspace)
    except ColourError as exc:
        said = f"inputs:{param}" if requested != "auto" else "the file's oiio:ColorSpace"
        raise BadInput(f"{said} {colourspace!r}: {exc}; set inputs:{param} to a colour space of the config",
                       file=path) from None


def stage_with_warp(shot_stage, warp_layer_path):
    """The shot stage with the warp's layer (an over of the model's points) on top, masked as
    the shot stage is (compute sees only the prims it declared)."""
    from pxr import Sdf, Usd

    root = Sdf.Layer.CreateAnonymous(".usda")
    root.subLayerPaths = [str(warp_layer_path), shot_stage.GetRootLayer().identifier]
    return Usd.Stage.OpenMasked(root, shot_stage.GetPopulationMask())


#: The parameters of a node that reads the warped model (render, and the passes drawn from it).
WARPED_MODEL_PARAMS = (
    Param("model", "prim", None, "the UsdGeom.Mesh the warp moved"),
    Param("camera", "prim", None, "the shot's UsdGeom.Camera"),
    Param("st_primvar", "token", "st", "the mesh's texture-coordinate primvar", animatable=False),
)


class RenderNode(NodeType):
    """Step (e): the warped model rendered with its texture (§3e), one node per layer (§7)."""

    name = "render"
    version = 2  # 2: texture colour space from the file (auto) and a wrap mode per axis
    doc = "Render the warped model with its texture (and matte), z-buffered and supersampled (§3e, §7)."
    environment = (OCIO_CONFIG,)
    inputs = (Input("mesh", MESH_OVER, "the warped mesh layer from warp (an over of the model's points)"),)
    params = (
        *WARPED_MODEL_PARAMS,
        Param("texture", "asset", "", "the texture image; st (0, 0) is its bottom-left corner"),
        Param("texture_colourspace", "string", "auto",
              "the texture's colour space: auto (what the file declares; untagged 8/16-bit sRGB, untagged "
              "float scene-linear) or an OCIO colour space name, e.g. 'sRGB Encoded Rec.709 (sRGB)', 'data'"),
        Param("wrap_u", "token", "auto", "how the texture wraps outside u in [0, 1]: auto (repeat if the mesh is "
              "celtex:periodicU, else clamp), repeat, clamp, mirror or black (transparent)",
              choices=("auto", *WRAPS)),
        Param("wrap_v", "token", "auto", "how the texture wraps outside v in [0, 1]: auto (repeat if the mesh is "
              "celtex:periodicV, else clamp), repeat, clamp, mirror or black (transparent)",
              choices=("auto", *WRAPS)),
        Param("matte", "asset", "", "optional matte image (first channel = opacity), the texture's size"),
        Param("supersample", "int", 4, "s x s samples per pixel for antialiasing", range=(1, 16)),
    )
    outputs = (Output("beauty", BEAUTY, "R, G, B, A premultiplied ACEScg and Z depth (schemas/files/render.md)"),)

    def compute(self, ctx) -> None:
        p = ctx.params
        if not p["texture"]:
            raise BadInput("inputs:texture names no image")
        (warp_layer,) = ctx.inputs["mesh"]
        mesh = shot_mesh(ctx, p["model"], stage=stage_with_warp(ctx.stage(), warp_layer), st_primvar=p["st_primvar"])
        image, texture = read_colour_image(p["texture"], p["texture_colourspace"], "texture", "texture_colourspace")
        pixels = image.pixels
        if pixels.shape[2] == 4:
            texture = np.concatenate([texture, pixels[..., 3:4]], axis=2)
        matte = None
        if p["matte"]:
            matte = _read_texture(p["matte"], "matte").pixels[..., 0]
            if matte.shape != pixels.shape[:2]:
                raise BadInput(f"the matte is {matte.shape[1]}x{matte.shape[0]}, the texture "
                               f"{pixels.shape[1]}x{pixels.shape[0]}", file=p["matte"])
        wrap = [auto_wrap(periodic) if p[name] == "auto" else p[name]
                for name, periodic in (("wrap_u", mesh.periodic_u), ("wrap_v", mesh.periodic_v))]
        rgba, depth = render_textured([TexturedMesh(mesh, texture, matte, *wrap)], shot_camera(ctx, p["camera"]),
                                      supersample=p["supersample"])
        write_exr(ctx.output("beauty"), np.concatenate([rgba, depth[..., None]], axis=2), ("R", "G", "B", "A", "Z"))
