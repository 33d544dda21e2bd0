"""One headless OpenGL context per process, and the camera and read-back glue around it.

celtex rasterizes through moderngl in a headless EGL context (DESIGN.md, "What must hold"):
Mesa's llvmpipe on machines without a GPU, the GPU driver where there is one. This module
holds what uv_render (§4.1) and render (§3e, §7) share: the cached context, the camera's
clip transform in GL's terms, float render targets, and reading them back into celtex
image space (origin top-left, rows down), which is GL's window space flipped vertically.
"""

from __future__ import annotations

import functools
from contextlib import ExitStack

import numpy as np

from celtex.nodes.camera import Camera

DEBIAN_PACKAGES = ("libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libgbm1", "libgl1")


class GLUnavailableError(RuntimeError):
    """No headless OpenGL 3.3+ context could be made on this machine."""


@functools.cache
def gl_context():
    """The process's shared headless moderngl context (EGL backend), made on first use.

    Raises
    ------
    GLUnavailableError
        When moderngl or EGL/Mesa is missing or too old; the message names the Debian
        packages that provide a software (llvmpipe) driver.
    """
    try:
        import moderngl
    except ImportError as error:
        raise GLUnavailableError(f"moderngl is not installed ({error}); pip install moderngl") from error
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=330)
    except Exception as error:  # moderngl/glcontext raise bare Exceptions for a missing libEGL
        raise GLUnavailableError(
            f"cannot create a headless OpenGL 3.3 context through EGL ({error}). On Debian or "
            f"Ubuntu install: apt-get install {' '.join(DEBIAN_PACKAGES)}"
        ) from error
    return ctx


def camera_space_points(camera: Camera, points_world: np.ndarray) -> np.ndarray:
    """World points (N, 3) to camera space (N, 3) as float32 vertex data.

    The world-to-camera transform is applied in float64 on the CPU so that large world
    offsets cost no GPU float32 precision; the vertex shader then applies only
    :func:`projection_uniform`.
    """
    return np.ascontiguousarray(camera.to_camera_space(points_world), dtype=np.float32)


def projection_uniform(camera: Camera, *, rows: tuple[int, int] | None = None) -> bytes:
    """``Camera.projection`` as the bytes of a GLSL ``mat4`` (column-major float32).

    With ``rows = (r0, r1)`` the projection is narrowed to the frustum slice that shows
    image rows [r0, r1) only, filling the whole viewport: clip y' = k (y - c w), where
    [c - 1/k, c + 1/k] is the slice's range of NDC y (image y maps to NDC 1 - 2 y / H).
    Rasterizing a tall image band by band this way samples the same points.
    """
    projection = camera.projection
    if rows is not None:
        r0, r1 = rows
        k = camera.height / (r1 - r0)
        centre = 1.0 - (r0 + r1) / camera.height
        narrow = np.eye(4)
        narrow[1, 1], narrow[1, 3] = k, -k * centre
        projection = narrow @ projection
    return np.ascontiguousarray(projection.T, dtype=np.float32).tobytes()


def check_target_size(width: int, height: int) -> None:
    """Raise ValueError unless a ``width`` x ``height`` render target fits this context."""
    limit = int(gl_context().info["GL_MAX_TEXTURE_SIZE"])
    if width < 1 or height < 1:
        raise ValueError(f"render target must be at least 1 x 1 pixels, got {width} x {height}")
    if width > limit or height > limit:
        raise ValueError(f"render target {width} x {height} exceeds this OpenGL's limit of {limit} pixels a side")


def read_attachment(framebuffer, attachment: int, components: int, dtype: str = "f4") -> np.ndarray:
    """Read one colour attachment into an image-space array (H, W, components).

    GL's row 0 is the bottom of the image; celtex's is the top, so rows are flipped.
    """
    width, height = framebuffer.size
    data = framebuffer.read(attachment=attachment, components=components, dtype=dtype)
    image = np.frombuffer(data, dtype=np.dtype(dtype)).reshape(height, width, components)
    return np.ascontiguousarray(image[::-1])


def owned(resources: ExitStack, gl_object):
    """Register a moderngl object for release when ``resources`` closes, and return it.

    The context lives for the whole process, so every texture, buffer and framebuffer a
    render makes must be released when the render ends, or repeated frames leak memory.
    """
    resources.callback(gl_object.release)
    return gl_object
