"""Ground-truth cases for the quality yardstick: a model, the same model deformed in 3-D, a camera.

Each case's deformed model has the undeformed model's topology and st, so its uv-image is
the exact texture a perfect method would put on each pixel of the drawing (its outline).
The deformations are the paper's own examples of what a 2-D warp cannot do (§3: "3-D
effects for the texture such as self-occlusion and foreshortening"; Figures 2, 8, 11):

- ``ball``: the beach ball squashed on contact (Figure 11);
- ``stairs``: a flat carpet folded down a flight of stairs that recedes from the camera,
  so its risers face away and are hidden (Figure 8);
- ``control``: the ball as it is, the yardstick's zero;
- ``curl``: the carpet of Figure 3 whose half-rolled back curls on over and down in front
  of itself (self-occlusion, and its underside showing).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from celtex.nodes.camera import Camera, look_at_camera
from celtex.nodes.mesh import TriMesh, bent_sheet, grid_patch, uv_sphere

WIDTH, HEIGHT = 480, 360


@dataclass(frozen=True)
class TruthCase:
    """An undeformed model, its 3-D deformation (same topology and st), and the camera."""

    name: str
    model: TriMesh
    deformed: TriMesh
    camera: Camera
    periodic: tuple[bool, bool]
    about: str


def ball() -> TruthCase:
    """A unit uv-sphere resting on y = -1, squashed to 1.3 x 0.7 x 1.3 about its contact point."""
    model = uv_sphere(1.0, 64, 32)
    contact = np.array([0.0, -1.0, 0.0])
    deformed = replace(model, points=contact + (model.points - contact) * [1.3, 0.7, 1.3])
    camera = look_at_camera((0.0, 0.6, 6.0), (0.0, -0.2, 0.0), vertical_fov_deg=24.0, width=WIDTH, height=HEIGHT)
    return TruthCase("ball", model, deformed, camera, (True, False), "uv-sphere squashed 1.3 x 0.7 on contact")


STEP_TREAD, STEP_RISE, STEPS = 0.7, 0.35, 4


def _stairs_profile(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(z, y) of the point at arc length ``s`` along a carpet going down STEPS stairs towards -z:
    a tread of STEP_TREAD, then a riser of STEP_RISE straight down, repeated."""
    period = STEP_TREAD + STEP_RISE
    k = np.minimum(np.floor(s / period), STEPS - 1)
    r = s - k * period
    on_tread = r <= STEP_TREAD
    z = -(k * STEP_TREAD + np.where(on_tread, r, STEP_TREAD))
    y = -(k * STEP_RISE + np.where(on_tread, 0.0, np.minimum(r - STEP_TREAD, STEP_RISE)))
    return z, y


def stairs() -> TruthCase:
    """A 1.6-wide flat carpet on the floor (v away from the camera) laid down four stairs."""
    length = STEPS * (STEP_TREAD + STEP_RISE) - STEP_RISE
    flat = grid_patch(1.6, length, 32, 4 * 44)
    st = flat.st
    model = replace(flat, points=np.column_stack([flat.points[:, 0], np.zeros(len(st)), -st[:, 1] * length]))
    z, y = _stairs_profile(st[:, 1] * length)
    deformed = replace(model, points=np.column_stack([model.points[:, 0], y, z]))
    camera = look_at_camera((0.5, 1.5, 1.0), (0.0, -0.6, -1.6), vertical_fov_deg=58.0, width=WIDTH, height=HEIGHT)
    return TruthCase("stairs", model, deformed, camera, (False, False),
                     "flat carpet folded down 4 receding stairs (risers hidden)")


def curl() -> TruthCase:
    """Figure 3's carpet: the model's back rolls half a turn; the drawing's rolls on, over and down."""
    model = bent_sheet(2.0, 3.0, 1.0, 40, 150, curl_turns=0.55)
    deformed = bent_sheet(2.0, 3.0, 1.0, 40, 150, curl_turns=1.125)
    camera = look_at_camera((0.9, 1.3, 4.4), (0.0, 0.35, 0.0), vertical_fov_deg=40.0, width=WIDTH, height=HEIGHT)
    return TruthCase("curl", model, deformed, camera, (False, False),
                     "half-rolled carpet; the drawing's roll occludes itself")


def control() -> TruthCase:
    """The ball not deformed at all: every method should give the truth back (the yardstick's
    own zero: what is left is pixel sampling and marker fitting)."""
    case = ball()
    return replace(case, name="control", deformed=case.model, about="the ball undeformed (expect about 0)")


CASES = {"control": control, "ball": ball, "stairs": stairs, "curl": curl}
