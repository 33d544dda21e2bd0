"""Make the arm shot: an artist's real line art (three frames of a sleeved arm pointing up), a
crude model built here, and markers made by ``celtex markers auto`` (issue 12).

The drawings are not designed here: they are frames 2-0, 2-1 and 2-2 of the JoSTC clean line
art (GitHub MarkMoHR/JoSTC, ``sample_inputs/clean/raster/``, Apache-2.0; see ATTRIBUTION.md and
LICENSE beside this file), copied into art/ as frames 1-3. The model is what an artist would
rough out for them: the sleeve as one tube bent at the elbow (:func:`tube`), its centreline and
radii read off each drawing by eye (:data:`POSES`, image pixels), the cuff tipped towards the
camera so its rim shows as an ellipse. u runs round the tube (periodic), v from the cuff
(v = 0) to the shoulder end (v = 1). The hand and the elbow's crease are not modelled.

markers.usda is written with empty strokes and pairs scopes; ``celtex markers auto`` fills
them (see README.md beside this file). Run from anywhere: ``python sample_shots/arm/make_shot.py``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, Vt

from celtex.graph.provenance import stamp_layer
from celtex.nodes.camera import define_usd_camera
from celtex.nodes.imageio import write_png8
from celtex.nodes.mesh import TriMesh, _grid_triangles, write_usd_mesh

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parents[1].parent / "shared" / "testdata" / "lineart" / "jostc"
WIDTH = HEIGHT = 480
FRAMES = (1, 2, 3)
FOCAL_MM, APERTURE_MM, CAMERA_Z = 35.0, 36.0, 10.0
FOCAL_PX = WIDTH * FOCAL_MM / APERTURE_MM
N_U, N_V = 32, 40

#: Per frame: the sleeve's centreline (cuff, elbow, shoulder end) in image px, the radius (px)
#: at each of those three, and how far (px) the cuff stands nearer the camera than the elbow.
POSES = {
    1: (((238.0, 287.0), (320.0, 378.0), (418.0, 311.0)), (44.0, 42.0, 31.0), 35.0),
    2: (((195.0, 321.0), (312.0, 388.0), (412.0, 323.0)), (40.0, 33.0, 29.0), 30.0),
    3: (((181.0, 336.0), (312.0, 392.0), (410.0, 327.0)), (38.0, 28.0, 28.0), 30.0),
}


def _centreline(knots: np.ndarray, values: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniform in arc length along the polyline ``knots`` (rounded at its bend by
    a moving average) and ``values`` interpolated along it."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
    at = np.linspace(0.0, s[-1], n)
    line = np.stack([np.interp(at, s, knots[:, k]) for k in range(knots.shape[1])], axis=1)
    padded = np.concatenate([np.repeat(line[:1], 3, 0), line, np.repeat(line[-1:], 3, 0)])
    smooth = np.stack([np.convolve(padded[:, k], np.ones(7) / 7, mode="valid") for k in range(line.shape[1])], axis=1)
    return smooth, np.interp(at, s, values)


def tube(frame: int) -> TriMesh:
    """The sleeve at a frame: a tube round the bent centreline, world space, st on a grid."""
    (cuff, elbow, end), radii, lift = POSES[frame]
    knots = np.array([[*cuff, lift], [*elbow, 0.0], [*end, 0.0]])  # x, y (px), depth towards the camera (px)
    centre, radius = _centreline(knots, np.array(radii), N_V + 1)
    tangent = np.gradient(centre, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    across = np.stack([-tangent[:, 1], tangent[:, 0], np.zeros(len(tangent))], axis=1)
    across /= np.linalg.norm(across, axis=1, keepdims=True)
    third = np.cross(tangent, across)
    u, v = np.meshgrid(np.arange(N_U + 1) / N_U, np.arange(N_V + 1))
    theta = 2 * np.pi * u.reshape(-1)
    j = v.reshape(-1).astype(int)
    px = centre[j] + radius[j, None] * (np.cos(theta)[:, None] * across[j] + np.sin(theta)[:, None] * third[j])
    scale = CAMERA_Z / FOCAL_PX
    depth = px[:, 2] * scale
    points = np.stack([(px[:, 0] - WIDTH / 2) * scale * (CAMERA_Z - depth) / CAMERA_Z,
                       (HEIGHT / 2 - px[:, 1]) * scale * (CAMERA_Z - depth) / CAMERA_Z, depth], axis=1)
    st = np.stack([u.reshape(-1), v.reshape(-1) / N_V], axis=1)
    triangles, face = _grid_triangles(N_U, N_V)
    row = np.arange(len(st))
    source = (row // (N_U + 1)) * N_U + (row % (N_U + 1)) % N_U  # the seam u = 1 is the points of u = 0
    return TriMesh(points, triangles, st, face, source, periodic_u=True)


def make_texture(size: int = 256, checks: int = 8) -> np.ndarray:
    """A checker (8 round the sleeve, 8 along it): shows how the texture follows the drawing."""
    v, u = np.mgrid[0:size, 0:size] * checks // size
    light = ((u + v) % 2 == 0)[..., None]
    return np.where(light, [0.92, 0.85, 0.55], [0.55, 0.25, 0.2]).astype(np.float64)


def write_layers() -> None:
    model = Usd.Stage.CreateNew(str(HERE / "model.usda"))
    UsdGeom.Xform.Define(model, "/Model")
    geom = write_usd_mesh(model, "/Model/Mesh", tube(FRAMES[0]))
    for f in FRAMES:
        mesh = tube(f)
        geom.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(mesh.source_points().astype(np.float32)), f)
        low, high = mesh.points.min(axis=0), mesh.points.max(axis=0)
        geom.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.stack([low, high]).astype(np.float32)), f)
    stamp_layer(model.GetRootLayer(), "Model")
    model.GetRootLayer().Save()

    camera = Usd.Stage.CreateNew(str(HERE / "camera.usda"))
    define_usd_camera(camera, "/Camera", focal_length_mm=FOCAL_MM, horizontal_aperture_mm=APERTURE_MM,
                      width=WIDTH, height=HEIGHT, translate=(0, 0, CAMERA_Z))
    stamp_layer(camera.GetRootLayer(), "Camera")
    camera.GetRootLayer().Save()

    markers = Usd.Stage.CreateNew(str(HERE / "markers.usda"))
    markers.SetInterpolationType(Usd.InterpolationTypeHeld)
    UsdGeom.Scope.Define(markers, "/Markers")
    markers.DefinePrim("/Markers/Strokes")
    markers.DefinePrim("/Markers/Pairs")
    stamp_layer(markers.GetRootLayer(), "Markers")
    markers.GetRootLayer().Save()


def main() -> None:
    (HERE / "art").mkdir(exist_ok=True)
    for f in FRAMES:
        shutil.copy(SOURCE / f"2-{f - 1}.png", HERE / "art" / f"{f:04d}.png")
    shutil.copy(SOURCE / "LICENSE", HERE / "LICENSE")
    write_png8(HERE / "texture.png", make_texture())
    write_png8(HERE / "plate.png", np.full((HEIGHT, WIDTH, 3), [0.93, 0.92, 0.88]))
    write_layers()
    print(f"wrote the arm shot's art, texture, plate and layers in {HERE}; now run celtex markers auto")


if __name__ == "__main__":
    main()
