"""The temporal-coherence measure (tests/temporal_coherence.py) on cases whose answer is known,
and celtex's warp held to what it measures on a rolling, squashing ball (issue 13 item 6)."""

from dataclasses import replace

import numpy as np
import pytest
from temporal_coherence import FrameST, swim
from truth_markers import truth_marker_pairs

from celtex.nodes.camera import look_at_camera
from celtex.nodes.mesh import uv_sphere
from celtex.nodes.uv_render import render_uv_image
from celtex.nodes.warp_equations import warp_mesh_points

H, W = 60, 90


def sliding_plane(frame: int) -> dict:
    """A uv-image of a textured rectangle sliding 1.3 px to the right a frame."""
    y, x = np.mgrid[0:H, 0:W] + 0.5
    x0 = 10.0 + 1.3 * frame
    inside = (x > x0) & (x < x0 + 50.0) & (y > 8.0) & (y < 52.0)
    return {"u": np.where(inside, (x - x0) / 50.0, 0.0), "v": np.where(inside, (y - 8.0) / 44.0, 0.0),
            "id": inside.astype(np.float32)}


def slipped(image: dict, du: float, dv: float) -> dict:
    inside = image["id"] > 0
    return {**image, "u": np.where(inside, image["u"] + du, 0.0), "v": np.where(inside, image["v"] + dv, 0.0)}


@pytest.mark.parametrize("slips, swim_expected, boil_expected", [
    ([(0.0, 0.0)] * 5, 0.0, 0.0),                                    # the truth itself
    ([(0.02, -0.01)] * 5, 0.0, 0.0),                                 # a slip that never changes does not swim
    ([(0.004 * k, 0.003 * k) for k in range(5)], 0.005, 0.0),        # a steady drift: swims, does not boil
    ([(0.004 * (-1) ** k, 0.003 * (-1) ** k) for k in range(5)], 0.010, 0.020),  # jitter: swims and boils
])
def test_swim_and_boil_are_the_slip_s_first_and_second_differences_at_a_surface_point(
        slips, swim_expected, boil_expected):
    frames = [FrameST(sliding_plane(k), slipped(sliding_plane(k), du, dv)) for k, (du, dv) in enumerate(slips)]
    figures = swim(frames, (False, False))
    # the plane slides 1.3 px a frame: compared pixel for pixel instead of point for point,
    # the truth itself would "swim" by 0.026 in u; matched by st, only float32 rounding is left
    for name, expected in (("swim", swim_expected), ("boil", boil_expected)):
        for where in ("inside", "outline"):
            assert figures[f"{name}_{where}_mean"] == pytest.approx(expected, abs=1e-6), (name, where, figures)
            assert figures[f"{name}_{where}_p95"] == pytest.approx(expected, abs=1e-6), (name, where, figures)


def test_a_periodic_direction_wraps_the_slip():
    # the slip 0.99 in u on a periodic axis is -0.01: steady, so no swim
    frames = [FrameST(sliding_plane(k), slipped(sliding_plane(k), 0.99 if k % 2 else -0.01, 0.0)) for k in range(4)]
    assert swim(frames, (True, False))["swim_inside_mean"] == pytest.approx(0.0, abs=1e-6)
    assert swim(frames, (False, False))["swim_inside_mean"] == pytest.approx(1.0, abs=1e-6)


def rolling_ball(frames: int):
    """A ball rolling right at a steady speed as it squashes steadily more (0 to 0.2); the
    crude model rolls with it unsquashed. Steady: a coherent warp's slip drifts steadily
    too, so what its second difference (boil) finds is jitter, not acceleration."""
    model = uv_sphere(1.0, 48, 24)
    camera = look_at_camera((0.0, 0.6, 6.0), (0.0, -0.2, 0.0), vertical_fov_deg=30.0, width=240, height=180)
    for phase in np.linspace(0.0, 1.0, frames):
        squash, move, turn = 0.2 * phase, np.array([-0.6 + 1.2 * phase, 0.0, 0.0]), -1.2 * phase
        c, s = np.cos(turn), np.sin(turn)
        rolled = model.points @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T + move
        contact = move + [0.0, -1.0, 0.0]
        squashed = contact + (rolled - contact) * [1.0 + squash, 1.0 - squash, 1.0 + squash]
        yield replace(model, points=rolled), replace(model, points=squashed), camera


def test_a_slip_fixed_on_the_surface_does_not_swim_though_the_ball_rolls_and_squashes():
    # the truth itself with st displaced by a smooth field on the surface: its slip moves
    # with the surface, so all the measure may find is its pixel matching
    frames = []
    for _, drawn, camera in rolling_ball(6):
        st = drawn.st.copy()
        st[:, 0] += 0.03 * np.sin(2 * np.pi * st[:, 1])
        st[:, 1] += 0.02 * np.cos(2 * np.pi * st[:, 0])
        frames.append(FrameST(render_uv_image(drawn, camera), render_uv_image(replace(drawn, st=st), camera)))
    figures = swim(frames, (True, False))
    # measured 0.0002 inside, 0.0004 along the outline (mean), 0.0013 at most (boil p95 along
    # the outline), against 0.005 for one pixel's st
    assert max(figures[f"{n}_{w}_mean"] for n in ("swim", "boil") for w in ("inside", "outline")) < 0.001, figures
    assert max(figures[f"{n}_{w}_p95"] for n in ("swim", "boil") for w in ("inside", "outline")) < 0.003, figures


def test_celtex_s_warp_holds_the_texture_on_a_rolling_squashing_ball():
    periodic = (True, False)
    warped_frames, crude_frames = [], []
    for model, drawn, camera in rolling_ball(6):
        truth = render_uv_image(drawn, camera)
        pairs = truth_marker_pairs(model, drawn, truth, camera, periodic)
        warped = warp_mesh_points(model.points, camera, pairs, triangles=model.triangles)
        warped_frames.append(FrameST(truth, render_uv_image(replace(model, points=warped), camera)))
        crude_frames.append(FrameST(truth, render_uv_image(model, camera)))
    figures, crude = swim(warped_frames, periodic), swim(crude_frames, periodic)
    # measured: swim inside 0.0050 (p95 0.011), along the outline 0.0068 (0.014); boil inside
    # 0.0057 (0.014), along the outline 0.0068 (0.014); about one pixel's st (0.005), where a
    # slip fixed on the surface measures 0.0002. The crude model unwarped slips 0.021 / 0.033
    # (swim inside / outline) and boils 0.013 / 0.022.
    assert figures["swim_inside_mean"] < 0.0075 and figures["swim_outline_p95"] < 0.021, figures
    assert figures["boil_inside_mean"] < 0.0085 and figures["boil_outline_p95"] < 0.021, figures
    assert figures["swim_outline_mean"] < crude["swim_outline_mean"] / 3, (figures, crude)
