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
  of itself (self-occlusion, and its underside showing);
- ``stairs-posed``, ``curl-posed``: the same drawings with the crude model posed as the
  paper intends its models (roughly, in 3-D; the 2-D warp corrects the rest): folded down
  3 stairs for the drawing's 4, rolled to 70 % of the drawing's roll.

The flat-model cases measure what a 2-D warp can do from a model that is not posed at all.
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


def _stairs_profile(s: np.ndarray, steps: int = STEPS) -> tuple[np.ndarray, np.ndarray]:
    """(z, y) of the point at arc length ``s`` along a carpet going down ``steps`` stairs towards
    -z, as long and as deep in all as STEPS stairs: each a tread, then a riser straight down."""
    scale = STEPS / steps
    tread, rise = STEP_TREAD * scale, STEP_RISE * scale
    period = tread + rise
    k = np.minimum(np.floor(s / period), steps - 1)
    r = s - k * period
    on_tread = r <= tread
    z = -(k * tread + np.where(on_tread, r, tread))
    y = -(k * rise + np.where(on_tread, 0.0, np.minimum(r - tread, rise)))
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


def stairs_posed() -> TruthCase:
    """The stairs with a crude model posed as an animator would rough it in: folded down 3
    stairs where the drawing has 4 (the same length and drop). Its side borders are partly
    hidden (behind each tread's edge, the riser), so the drawing's borders come in pieces."""
    case = stairs()
    z, y = _stairs_profile(case.model.st[:, 1] * (STEPS * (STEP_TREAD + STEP_RISE) - STEP_RISE), steps=3)
    posed = replace(case.model, points=np.column_stack([case.model.points[:, 0], y, z]))
    return replace(case, name="stairs-posed", model=posed,
                   about="carpet down 4 stairs, the crude model folded down 3 (side borders partly hidden)")


def curl() -> TruthCase:
    """Figure 3's carpet: the model's back rolls half a turn; the drawing's rolls on, over and down."""
    model = bent_sheet(2.0, 3.0, 1.0, 40, 150, curl_turns=0.55)
    deformed = bent_sheet(2.0, 3.0, 1.0, 40, 150, curl_turns=1.125)
    camera = look_at_camera((0.9, 1.3, 4.4), (0.0, 0.35, 0.0), vertical_fov_deg=40.0, width=WIDTH, height=HEIGHT)
    return TruthCase("curl", model, deformed, camera, (False, False),
                     "half-rolled carpet; the drawing's roll occludes itself")


def curl_posed() -> TruthCase:
    """The curl with a crude model rolled to about 70 % of the drawing's roll (0.79 of 1.125
    turns), as an animator roughing in the pose, or a frame's timing off, would leave it."""
    case = curl()
    return replace(case, name="curl-posed", model=bent_sheet(2.0, 3.0, 1.0, 40, 150, curl_turns=0.79),
                   about="carpet rolled 1.125 turns, the crude model rolled 0.79 (70 %)")


def control() -> TruthCase:
    """The ball not deformed at all: every method should give the truth back (the yardstick's
    own zero: what is left is pixel sampling and marker fitting)."""
    case = ball()
    return replace(case, name="control", deformed=case.model, about="the ball undeformed (expect about 0)")


CASES = {"control": control, "ball": ball, "stairs": stairs, "curl": curl,
         "stairs-posed": stairs_posed, "curl-posed": curl_posed}


def ball_bounce(frames: int = 12, width: int = WIDTH, height: int = HEIGHT) -> list[TruthCase]:
    """The ball rolling to the right at a steady speed as it squashes steadily more on
    contact (Figure 11's motion, 0 to 0.3): the crude model rolls with the drawing but never
    squashes. Steady, so a coherent method's slip drifts steadily and its second difference
    (boil, tests/temporal_coherence.py) is jitter, not acceleration."""
    model = uv_sphere(1.0, 64, 32)
    camera = look_at_camera((0.0, 0.6, 6.0), (0.0, -0.2, 0.0), vertical_fov_deg=30.0, width=width, height=height)
    cases = []
    for k, phase in enumerate(np.linspace(0.0, 1.0, frames)):
        squash = 0.3 * phase
        move, turn = np.array([-0.8 + 1.6 * phase, 0.0, 0.0]), -1.6 * phase  # rolls: turns as it goes
        c, s_ = np.cos(turn), np.sin(turn)
        rolled = model.points @ np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]).T + move
        contact = move + [0.0, -1.0, 0.0]
        deformed = contact + (rolled - contact) * [1.0 + squash, 1.0 - squash, 1.0 + squash]
        cases.append(TruthCase(f"ball-bounce:{k}", replace(model, points=rolled), replace(model, points=deformed),
                               camera, (True, False), f"rolling ball squashed {squash:.2f}"))
    return cases


def curl_roll(frames: int = 12, width: int = WIDTH, height: int = HEIGHT) -> list[TruthCase]:
    """Figure 3's carpet rolling its back on at a steady rate from half a turn to 1.125
    turns; the crude model keeps its half turn."""
    model = bent_sheet(2.0, 3.0, 1.0, 40, 150, curl_turns=0.55)
    camera = look_at_camera((0.9, 1.3, 4.4), (0.0, 0.35, 0.0), vertical_fov_deg=40.0, width=width, height=height)
    return [TruthCase(f"curl-roll:{k}", model, bent_sheet(2.0, 3.0, 1.0, 40, 150, curl_turns=turns), camera,
                      (False, False), f"carpet rolled {turns:.2f} turns")
            for k, turns in enumerate(np.linspace(0.55, 1.125, frames))]


#: Ground-truth sequences for the temporal-coherence measure (bench/coherence.py).
SEQUENCES = {"ball-bounce": ball_bounce, "curl-roll": curl_roll}
