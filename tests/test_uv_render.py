"""The uv-image (paper §4.1) against analytic answers: a sphere, planes, the glTF uv test."""

import numpy as np
import pytest
from scipy import ndimage

from celtex.nodes.camera import look_at_camera
from celtex.nodes.mesh import grid_patch, mesh_from_usd, uv_sphere
from celtex.nodes.uv_render import UV_PASSES, render_uv_image

RADIUS, DISTANCE, FOV, SIZE = 1.0, 5.0, 30.0, 256


def pixel_centres(camera):
    """Image-space centres (H*W, 2) of every pixel, row-major."""
    cols, rows = np.meshgrid(np.arange(camera.width) + 0.5, np.arange(camera.height) + 0.5)
    return np.column_stack([cols.ravel(), rows.ravel()])


def pixel_rays(camera):
    """Unit world directions (H*W, 3) of the rays through every pixel centre."""
    eye = camera.camera_to_world[:3, 3]
    far = camera.unproject(pixel_centres(camera), np.ones(camera.width * camera.height))
    d = far - eye
    return eye, d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def sphere_view():
    """A fine sphere (262k triangles, chord sag < 4e-5 r) on the optical axis, and its uv-image."""
    camera = look_at_camera((0, 0, DISTANCE), (0, 0, 0), vertical_fov_deg=FOV, width=SIZE, height=SIZE)
    return camera, render_uv_image(uv_sphere(RADIUS, 512, 256), camera, texture_id=2)


def test_passes_have_the_documented_layout(sphere_view):
    _, image = sphere_view
    assert list(image) == list(UV_PASSES)
    for name, array in image.items():
        assert array.dtype == np.float32
        assert array.shape == ((SIZE, SIZE, 3) if name == "P" else (SIZE, SIZE))
    background = image["id"] == 0
    assert set(np.unique(image["id"])) == {0.0, 2.0}
    assert np.all(image["Z"][background] == np.inf) and np.all(np.isfinite(image["Z"][~background]))
    assert np.all(image["u"][background] == 0) and np.all(image["v"][background] == 0)
    assert np.all(image["P"][background] == 0) and np.all(image["face"][background] == -1)


def test_sphere_coverage_is_the_analytic_perspective_disk(sphere_view):
    camera, image = sphere_view
    # the tangent cone has half-angle asin(r / d): image radius f tan(asin(r / d))
    focal = (SIZE / 2) / np.tan(np.radians(FOV) / 2)
    disk_radius = focal * RADIUS / np.sqrt(DISTANCE**2 - RADIUS**2)
    dist = np.linalg.norm(pixel_centres(camera) - SIZE / 2, axis=1).reshape(SIZE, SIZE)
    covered = image["id"] > 0
    wrong = covered != (dist < disk_radius)
    # a pixel is covered iff its centre is inside: only centres within 0.1 px of the circle
    # may disagree (the inscribed polygon is inset by < 0.01 px here)
    assert np.all(np.abs(dist[wrong] - disk_radius) < 0.1)
    assert abs(covered.sum() - np.pi * disk_radius**2) < 2 * np.pi * disk_radius * 0.1


def test_position_lies_on_the_sphere_and_depth_is_its_camera_depth(sphere_view):
    camera, image = sphere_view
    covered = image["id"] > 0
    points = image["P"][covered].astype(np.float64)
    assert np.abs(np.linalg.norm(points, axis=1) - RADIUS).max() < 1e-4 * RADIUS
    _, depth = camera.project(points)
    assert np.abs(image["Z"][covered] - depth).max() < 1e-5 * DISTANCE
    # visible surface only: every P is on the camera's side of the sphere
    assert np.all(points[:, 2] > 0)


def test_uv_matches_the_ray_sphere_hit(sphere_view):
    camera, image = sphere_view
    eye, rays = pixel_rays(camera)
    b = rays @ eye
    disc = b**2 - (eye @ eye - RADIUS**2)
    hit_rays = disc > 0
    t = -b[hit_rays] - np.sqrt(disc[hit_rays])
    hit = eye + t[:, None] * rays[hit_rays]
    cosine = -np.einsum("ij,ij->i", hit / RADIUS, rays[hit_rays])
    u = np.mod(np.arctan2(hit[:, 0], hit[:, 2]) / (2 * np.pi), 1.0)
    v = np.arccos(np.clip(-hit[:, 1] / RADIUS, -1, 1)) / np.pi
    rendered_u = image["u"].ravel()[hit_rays]
    rendered_v = image["v"].ravel()[hit_rays]
    rendered_z = image["Z"].ravel()[hit_rays]
    # away from grazing incidence and from the u seam (where either side is right)
    good = (cosine > 0.3) & (np.abs(u - 0.5) < 0.49)
    assert good.sum() > 10000
    assert np.abs(rendered_u[good] - u[good]).max() < 1e-4  # measured 2.2e-5
    assert np.abs(rendered_v[good] - v[good]).max() < 1e-4
    # the ray meets the inscribed triangle behind the sphere by at most the chord sag
    # (< 4e-5 r for these triangles) over the incidence cosine, plus float32 rounding
    depth = -camera.to_camera_space(hit)[:, 2]
    assert np.all(np.abs(rendered_z[good] - depth[good]) < 4e-5 * RADIUS / cosine[good] + 1e-5)


def test_interpolation_is_perspective_correct_on_a_slanted_plane():
    # one quad (two triangles) tilted 60 degrees away: affine (screen-space) interpolation
    # would be off by several percent of u; perspective-correct is exact up to float32
    patch = grid_patch(4.0, 4.0, 1, 1)
    angle = np.radians(60)
    rotate_x = np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]])
    tilted = type(patch)(patch.points @ rotate_x.T, patch.triangles, patch.st, patch.face_index, patch.source_point)
    camera = look_at_camera((0, 0, 4), (0, 0, 0), vertical_fov_deg=60, width=128, height=128)
    image = render_uv_image(tilted, camera)
    eye, rays = pixel_rays(camera)
    normal = rotate_x @ np.array([0, 0, 1.0])
    t = -(eye @ normal) / (rays @ normal)
    local = (eye + t[:, None] * rays) @ rotate_x  # back into the patch's own plane
    u, v = local[:, 0] / 4 + 0.5, local[:, 1] / 4 + 0.5
    inside = (u > 0.01) & (u < 0.99) & (v > 0.01) & (v < 0.99)
    assert inside.sum() > 2000
    assert np.all(image["id"].ravel()[inside] == 1)
    assert np.abs(image["u"].ravel()[inside] - u[inside]).max() < 1e-4
    assert np.abs(image["v"].ravel()[inside] - v[inside]).max() < 1e-4


def test_several_meshes_keep_their_ids_faces_and_depth_order():
    near, far = grid_patch(2.0, 2.0, 4, 4), grid_patch(2.0, 2.0, 4, 4)
    moved = lambda m, dx, dz: type(m)(m.points + (dx, 0, dz), m.triangles, m.st, m.face_index, m.source_point)  # noqa: E731
    camera = look_at_camera((0, 0, 5), (0, 0, 0), vertical_fov_deg=40, width=160, height=120)
    image = render_uv_image([(moved(far, 0.5, -1.0), 7), (moved(near, -0.5, 0.0), 3)], camera)
    xy, depth = camera.project(np.array([[-1.0, 0.0, 0.0], [1.25, 0.0, -1.0], [0.25, 0.0, 0.0]]))
    pick = lambda name, k: image[name][int(xy[k, 1]), int(xy[k, 0])]  # noqa: E731
    assert pick("id", 0) == 3 and pick("id", 1) == 7
    assert pick("id", 2) == 3  # both cover it: the nearer wins
    assert np.isclose(pick("Z", 2), depth[2], rtol=1e-5)
    # face index of the near patch = its grid cell j * n_u + i, from the analytic st
    covered = image["id"] == 3
    u, v = image["u"][covered], image["v"][covered]
    away_from_edges = (np.abs(u * 4 - np.round(u * 4)) > 0.05) & (np.abs(v * 4 - np.round(v * 4)) > 0.05)
    cell = np.floor(v * 4) * 4 + np.floor(u * 4)
    assert np.array_equal(image["face"][covered][away_from_edges], cell[away_from_edges])


def test_an_empty_view_is_a_valid_empty_uv_image():
    camera = look_at_camera((0, 0, 5), (0, 0, 10), vertical_fov_deg=30, width=64, height=48)
    image = render_uv_image(uv_sphere(1.0, 16, 8), camera)
    assert np.all(image["id"] == 0) and np.all(image["Z"] == np.inf) and np.all(image["face"] == -1)
    assert render_uv_image([], camera)["id"].shape == (48, 64)


def test_bad_texture_ids_are_refused():
    camera = look_at_camera((0, 0, 5), (0, 0, 0), vertical_fov_deg=30, width=8, height=8)
    with pytest.raises(ValueError, match=r"texture ids must be integers in \[1, 2\*\*24\)"):
        render_uv_image([(grid_patch(1, 1, 1, 1), 0)], camera)


CORNERS = ("top left", "top right", "bottom left", "bottom right")


def corner_patches(mask):
    """Masks of the four corner regions (a fifth of each side) of a mask's bounding box."""
    (rows, cols), = ndimage.find_objects(mask.astype(int))
    h, w = rows.stop - rows.start, cols.stop - cols.start
    r, c = max(h // 5, 1), max(w // 5, 1)
    patches = []
    for top in (True, False):
        for left in (True, False):
            patch = np.zeros_like(mask)
            rr = slice(rows.start, rows.start + r) if top else slice(rows.stop - r, rows.stop)
            cc = slice(cols.start, cols.start + c) if left else slice(cols.stop - c, cols.stop)
            patch[rr, cc] = True
            patches.append(patch)
    return patches


def test_uv_orientation_matches_the_texture_coordinate_test(testdata):
    import OpenImageIO as oiio
    from pxr import Usd, UsdShade

    folder = testdata / "usd/TextureCoordinateTest"
    screenshot = oiio.ImageBuf(str(folder / "screenshot/screenshot.png")).get_pixels(oiio.FLOAT)[..., :3]
    template = oiio.ImageBuf(str(folder / "TextureCoordinateTemplate.png")).get_pixels(oiio.FLOAT)
    template_dark = template[..., :3].mean(axis=2) < 0.3  # the checkered corner marks

    stage = Usd.Stage.Open(str(folder / "TextureCoordinateTest.usda"))
    names = ("TopLeft", "TopRight", "BottomLeft", "BottomRight")
    meshes, tints = [], {}
    for k, name in enumerate(names, start=1):
        prim = stage.GetPrimAtPath(f"/Asset/Scenes/Scene/{name}Obj/{name}Mesh/submesh")
        meshes.append((mesh_from_usd(prim, Usd.TimeCode.Default(), st_primvar="st0"), k))
        material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
        scale = material.GetPrim().GetChild("TextureMapper").GetAttribute("inputs:scale").Get()
        tints[k] = np.array(scale)[:3]  # the material's tint of the white template
    camera = look_at_camera((0, 0, 6), (0, 0, 0), vertical_fov_deg=30, width=300, height=300)
    image = render_uv_image(meshes, camera)

    # Where the screenshot shows each material: its quad is the region nearest that tint.
    coloured = np.ptp(screenshot, axis=2) > 0.4
    labels, count = ndimage.label(coloured)
    sizes = ndimage.sum(coloured, labels, range(1, count + 1))
    for label in np.flatnonzero(sizes > 2000) + 1:
        region = labels == label
        colour = np.median(screenshot[region], axis=0) ** 2.2  # sRGB to linear, roughly
        k = min(tints, key=lambda k: np.linalg.norm(tints[k] / tints[k].max() - colour / colour.max()))
        mine = image["id"] == k
        # the same quadrant of the image, in the screenshot and in the uv-image
        shot_centre = np.argwhere(region).mean(axis=0) - 150
        my_centre = np.argwhere(mine).mean(axis=0) - 150
        assert np.all(np.sign(shot_centre) == np.sign(my_centre)), names[k - 1]
        # u grows to the right and v grows upward (row index down) in the image
        rows, cols = np.nonzero(mine)
        design = np.column_stack([cols, rows, np.ones(len(rows))])
        (du_dx, du_dy, _), *_ = np.linalg.lstsq(design, image["u"][mine], rcond=None)
        (dv_dx, dv_dy, _), *_ = np.linalg.lstsq(design, image["v"][mine], rcond=None)
        assert du_dx > 0 and dv_dy < 0 and abs(du_dy) < 1e-3 * du_dx and abs(dv_dx) < 1e-3 * -dv_dy
        # the screenshot's checkered corner of this quad is where our st reaches the
        # template's checkered corner (st (0, 0) is the texture's bottom-left)
        shot_dark = [np.mean(screenshot[p].mean(axis=1) < 0.2) for p in corner_patches(region)]
        my_dark = []
        for p in corner_patches(mine):
            row = np.clip(((1 - image["v"][p]) * 512).astype(int), 0, 511)
            col = np.clip((image["u"][p] * 512).astype(int), 0, 511)
            my_dark.append(template_dark[row, col].mean())
        assert np.argmax(shot_dark) == np.argmax(my_dark) == k - 1, (names[k - 1], shot_dark, my_dark)


def test_a_missing_egl_says_which_packages_to_install(monkeypatch):
    import moderngl

    from celtex.nodes.gl import GLUnavailableError, gl_context

    def no_egl(*args, **kwargs):
        raise Exception("libEGL.so.1: cannot open shared object file")  # what glcontext raises

    monkeypatch.setattr(moderngl, "create_context", no_egl)
    with pytest.raises(GLUnavailableError, match="libEGL.so.1.*apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libgl1"):
        gl_context.__wrapped__()  # the uncached body: the process's real context is untouched
