"""Silhouette and border detection (§4.1) on uv-images ray cast from analytic surfaces."""

import numpy as np
import pytest
from analytic_surfaces import BentSheet, Rectangle, Sphere, render_uv_image

from celtex.nodes.camera import look_at_camera
from celtex.nodes.silhouette import UvImageError, classify, find_chains

SPHERE_EYE = np.array([0.0, -6.0, 3.5])  # above the equator: the north pole is inside the disc


def _shoelace(xy):
    return 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])


@pytest.fixture(scope="module")
def sphere_scene():
    camera = look_at_camera(SPHERE_EYE, (0, 0, 0), (0, 0, 1), vertical_fov_deg=40, width=512, height=512)
    sphere = Sphere((0, 0, 0), 1.0)
    return camera, sphere, render_uv_image(camera, [sphere])


@pytest.fixture(scope="module")
def rectangle_scene():
    camera = look_at_camera((1.5, -4, 3), (0.3, 0.2, 0), (0, 0, 1), vertical_fov_deg=40, width=512, height=512)
    rect = Rectangle((-1, -0.7, 0), (2.2, 0, 0.3), (0.3, 1.6, 0))
    return camera, rect, render_uv_image(camera, [rect])


CARPET_EYE = np.array([0.4, 2.0, 8.0])


@pytest.fixture(scope="module")
def carpet_scene():
    camera = look_at_camera(CARPET_EYE, (0, 0.6, 0.9), (0, 1, 0), vertical_fov_deg=35, width=256, height=256)
    sheet = BentSheet()
    return camera, sheet, render_uv_image(camera, [sheet])


def test_sphere_with_periodic_u_gives_one_closed_silhouette(sphere_scene):
    camera, sphere, uv = sphere_scene
    pole_xy, _ = camera.project(sphere.point([0.0], [0.0]))
    assert 0 < pole_xy[0, 0] < 512 and uv["id"][int(pole_xy[0, 1]), int(pole_xy[0, 0])] == 1  # the pole is in view
    chains = find_chains(uv, periodic=sphere.periodic)
    assert [(c.label, c.closed) for c in chains] == [("silhouette", True)]
    chain = chains[0]
    # the closed staircase encloses exactly the covered pixels, walked with them on the left:
    # counter-clockwise on screen, i.e. a negative shoelace area in y-down image coordinates
    assert _shoelace(chain.xy) == -np.count_nonzero(uv["id"])


def test_chain_points_are_pixel_corners_in_unit_steps_with_the_closer_pixel_on_the_left(sphere_scene):
    _, sphere, uv = sphere_scene
    (chain,) = find_chains(uv, periodic=sphere.periodic)
    xy = chain.xy
    np.testing.assert_array_equal(xy, np.round(xy))
    step = np.roll(xy, -1, axis=0) - xy
    assert np.all(np.abs(step).sum(axis=1) == 1)
    mid = xy + 0.5 * step
    left = mid + 0.5 * np.stack([step[:, 1], -step[:, 0]], axis=1)  # left as seen on screen (y down)
    right = mid - 0.5 * np.stack([step[:, 1], -step[:, 0]], axis=1)
    covered = uv["id"] > 0
    assert np.all(covered[left[:, 1].astype(int), left[:, 0].astype(int)])
    assert not np.any(covered[right[:, 1].astype(int), right[:, 0].astype(int)])


def test_chain_carries_the_surface_data_beside_each_corner(sphere_scene):
    camera, sphere, uv = sphere_scene
    (chain,) = find_chains(uv, periodic=sphere.periodic)
    # st and P come from the closer pixels beside each corner: the surface at st, and P,
    # both project onto the corner to within a pixel centre's offset from it
    at_st, _ = camera.project(sphere.point(chain.st[:, 0], chain.st[:, 1]))
    at_P, _ = camera.project(chain.P)
    assert np.max(np.linalg.norm(at_st - chain.xy, axis=1)) < np.sqrt(0.5) + 0.01
    assert np.max(np.linalg.norm(at_P - chain.xy, axis=1)) < np.sqrt(0.5) + 0.01
    assert chain.texture_id == 1


def test_sphere_without_the_periodic_flag_still_has_no_seam_edge(sphere_scene):
    # the u = 0 ≡ 1 seam joins neighbouring surface points: the 3-D gap test keeps it out,
    # so every edge still lies between the sphere and the background
    _, _, uv = sphere_scene
    edges = classify(uv, periodic=(False, False))
    assert len(edges["tail"]) > 0
    assert not np.any(uv["id"].ravel()[edges["p2"]] > 0)


def test_oblique_rectangle_gives_its_four_borders(rectangle_scene):
    camera, rect, uv = rectangle_scene
    chains = find_chains(uv)
    assert sorted(c.label for c in chains) == ["border:u0", "border:u1", "border:v0", "border:v1"]
    for chain in chains:
        axis = 0 if chain.label[-2] == "u" else 1
        extremum = float(chain.label[-1])
        # the closer pixels hug the border in parameter space (within a pixel's step)
        assert np.median(np.abs(chain.st[:, axis] - extremum)) < 0.01
        assert not chain.closed


def test_bent_sheet_shows_four_borders_and_an_upper_and_lower_silhouette(carpet_scene):
    _, sheet, uv = carpet_scene
    chains = find_chains(uv, periodic=sheet.periodic)
    labels = {c.label for c in chains}
    assert labels == {"silhouette", "border:u0", "border:u1", "border:v0", "border:v1"}
    sil = [c for c in chains if c.label == "silhouette"]
    assert len(sil) == 2
    upper, lower = sorted(sil, key=lambda c: c.xy[:, 1].mean())
    assert upper.xy[:, 1].mean() < lower.xy[:, 1].mean() - 30
    # an extruded sheet's silhouettes are rulings (constant v) where the line from the eye's
    # profile-plane position touches the profile: each chain sits on one such tangency
    tangencies = sheet.silhouette_v(CARPET_EYE)
    for chain in (upper, lower):
        v = np.median(chain.st[:, 1])
        assert np.min(np.abs(tangencies - v)) < 0.03
        assert np.ptp(chain.st[:, 0]) > 0.85  # it spans the sheet's width


def test_nearer_model_is_the_closer_pixel_and_keeps_its_id():
    camera = look_at_camera((0, -6, 0.5), (0, 0, 0), (0, 0, 1), vertical_fov_deg=40, width=128, height=128)
    back = Rectangle((-6, 2, -6), (12, 0, 0), (0, 0, 12))  # fills the view behind the sphere
    uv = render_uv_image(camera, [back, Sphere((0, 0, 0), 1.0)])
    # the sphere's pole lies on its silhouette here: a point, not a border
    chains = find_chains(uv, periodic=(True, False), borders=())
    assert [(c.label, c.texture_id, c.closed) for c in chains] == [("silhouette", 2, True)]


def test_empty_and_featureless_uv_images_give_no_chains():
    H, W = 16, 20
    empty = {"u": np.zeros((H, W), np.float32), "v": np.zeros((H, W), np.float32), "id": np.zeros((H, W), np.float32),
             "Z": np.full((H, W), np.inf, np.float32), "P": np.zeros((H, W, 3), np.float32)}
    assert find_chains(empty) == []
    camera = look_at_camera((0, -3, 0), (0, 0, 0), (0, 0, 1), vertical_fov_deg=30, width=W, height=H)
    full = render_uv_image(camera, [Rectangle((-5, 0, -5), (10, 0, 0), (0, 0, 10))])
    assert np.all(full["id"] == 1)
    assert find_chains(full) == []


def test_malformed_uv_images_are_refused(sphere_scene):
    _, _, uv = sphere_scene
    with pytest.raises(UvImageError, match="lacks"):
        find_chains({k: uv[k] for k in ("u", "v", "id")})
    bad = dict(uv, Z=uv["Z"][:-1])
    with pytest.raises(UvImageError, match="'Z' has shape"):
        find_chains(bad)
    with pytest.raises(UvImageError, match="whole numbers"):
        find_chains(dict(uv, id=uv["id"] - 0.5))
    nan_u = uv["u"].copy()
    nan_u[256, 256] = np.nan
    with pytest.raises(UvImageError, match="finite"):
        find_chains(dict(uv, u=nan_u))


def test_a_pinch_where_four_edges_meet_splits_the_chains_there():
    # two 2x2 squares touching only at the corner (x, y) = (4, 4)
    H = W = 8
    ids = np.zeros((H, W), np.float32)
    ids[2:4, 2:4] = 1
    ids[4:6, 4:6] = 1
    rows, cols = np.mgrid[0:H, 0:W]
    uv = {"u": (cols / W).astype(np.float32), "v": (rows / H).astype(np.float32), "id": ids,
          "Z": np.where(ids > 0, 1.0, np.inf).astype(np.float32),
          "P": np.stack([cols, rows, np.zeros_like(cols)], axis=-1).astype(np.float32) * 0.01}
    chains = find_chains(uv, borders=())
    assert len(chains) == 2 and not any(c.closed for c in chains)
    for chain in chains:
        # each square's outline, 8 edges, broken open at the pinch corner
        assert len(chain.xy) == 9
        np.testing.assert_array_equal(chain.xy[0], [4, 4])
        np.testing.assert_array_equal(chain.xy[-1], [4, 4])
    again = find_chains(uv, borders=())
    assert all(np.array_equal(a.xy, b.xy) for a, b in zip(chains, again))


def test_chains_broken_where_colour_jumps_are_stitched_at_a_shared_corner():
    # an outline broken in two where u jumps (a pole on the silhouette): one closed chain
    from celtex.nodes.curves import Chain
    from celtex.nodes.silhouette import stitch_chains

    square = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]], float)
    first, second = square[:5], np.concatenate([square[4:], square[:1]])
    parts = [Chain("silhouette", False, p, np.zeros((len(p), 2)), np.zeros((len(p), 3)), 1) for p in (first, second)]
    (joined,) = stitch_chains(parts)
    assert joined.closed
    np.testing.assert_array_equal(joined.xy, square)
    other = Chain("border:u0", False, second, np.zeros((len(second), 2)), np.zeros((len(second), 3)), 1)
    assert len(stitch_chains([parts[0], other])) == 2  # different kinds stay apart


def test_seam_spurs_are_dropped_so_the_outline_closes():
    from celtex.nodes.curves import Chain
    from celtex.nodes.silhouette import stitch_chains

    square = np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2], [1, 2], [0, 2], [0, 1]], float)
    first, second = square[:5], np.concatenate([square[4:], square[:1]])
    spur = np.array([[3, 2], [2, 2]], float)  # one pixel boundary ending on the outline's corner
    parts = [Chain("silhouette", False, p, np.zeros((len(p), 2)), np.zeros((len(p), 3)), 1) for p in (first, spur, second)]
    (joined,) = stitch_chains(parts)
    assert joined.closed and len(joined.xy) == 8


@pytest.mark.parametrize("tilt_deg", [0, 20, 45, 70, 90, 110, 135, 160])
def test_a_small_sphere_has_one_closed_silhouette_wherever_its_pole_is(tilt_deg):
    # an eye of a few pixels (the fish's): poles and the uv seam cross its outline at every tilt
    from dataclasses import replace

    from celtex.nodes.mesh import border_labels, uv_sphere
    from celtex.nodes.uv_render import render_uv_image

    a = np.radians(tilt_deg)
    tilt = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    sphere = uv_sphere(0.25, 24, 12)
    sphere = replace(sphere, points=sphere.points @ tilt.T)
    camera = look_at_camera((0, 0, 10), (0, 0, 0), vertical_fov_deg=30, width=160, height=120)
    chains = find_chains(render_uv_image(sphere, camera), periodic=(True, False), borders=border_labels(sphere))
    assert [(c.label, c.closed) for c in chains] == [("silhouette", True)]
