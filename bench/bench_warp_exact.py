"""The warp's second stage (nodes/warp_exact.py) against the candidates it was chosen from.

For each test scene (tests/warp_fixtures.py: the ball squashed, the carpet bent; then each
with extra markers, §6.3, drawn where the squash or bend puts them — consistent with the
other markers — and the carpet's also drawn 5–7 px off it, the pull that opens gaps in the
paper's form) it prints, for eq. (4) alone and for each candidate second stage:

- ``hit``: the largest distance (px) from a warped marker sample to its drawing sample;
- ``curve``: the mean and largest distance (px) from the model markers, densely (2001
  points a curve, between the samples too), warped, to their drawing markers;
- ``edge``: the mean distance (px) from the rendered warped mesh's alpha = 0.5 contour to
  the drawn outline (the drawing markers of the outline pairs: all but the extra markers);
- ``flips``: front-facing triangles (by more than 1°) whose screen orientation the warp
  reverses, as tests/test_warp_exact.py counts them;
- ``|δ|``: the largest move (px) of a vertex by the second stage, and ``ms``: its time at
  the vertices (process time, one core; on the first row, eq. (4)'s own time, for scale).

Candidates: celtex's (the residuals D_k − q₄(M_k) interpolated by compact inverse-distance
weights, φ = (1/s² − 1)², radius ρ); the same weights blending in each sample's own eq. (1)
(its frame) instead of a constant; a Wendland C² radial basis function and scipy's thin-plate
spline (``RBFInterpolator``) solved to interpolate the residuals, on samples merged where
they coincide (else their systems are singular). Then celtex's radius ρ swept on the ball
with three extra markers.

Run: ``.venv/bin/python bench/bench_warp_exact.py``. Figures are printed, never asserted.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, before numpy loads its BLAS

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.interpolate import RBFInterpolator  # noqa: E402
from scipy.spatial.distance import cdist  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from celtex.nodes.mesh import TriMesh  # noqa: E402
from celtex.nodes.render import TexturedMesh, render_textured  # noqa: E402
from celtex.nodes.warp_equations import adjust_ordinates, coordinate_systems, warp_screen_points  # noqa: E402
from celtex.nodes.warp_exact import marker_lengths  # noqa: E402
from scipy.spatial import cKDTree  # noqa: E402
from test_ball_shot import alpha_edge  # noqa: E402
from warp_fixtures import (  # noqa: E402
    BALL_EYE, CARPET_EYE, DENSE, Curve, ball_camera, ball_mesh, bend, carpet, carpet_camera, carpet_curves,
    carpet_mesh, distance_to_polyline, marker_pair, sphere_silhouette, sphere_st, squash,
)


def flipped(camera, mesh, q_xy, eye) -> int:
    """Front-facing triangles (by more than 1°) that the warp turns over on screen, as
    tests/test_warp_exact.py counts them (leaving out those with no area on screen to begin
    with: the fixture sphere's pole rows repeat the pole point)."""
    tri, p = mesh.triangles, mesh.points
    normal = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    view = np.asarray(eye) - p[tri].mean(axis=1)
    facing = np.einsum("ij,ij->i", normal, view) > np.sin(np.radians(1.0)) * np.linalg.norm(normal, axis=1) \
        * np.linalg.norm(view, axis=1)

    def area(xy):
        e1, e2 = xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 0]]
        return e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]

    before = area(camera.project(p)[0])
    return int(np.sum(facing & (np.abs(before) > 1e-6) & (np.sign(before) != np.sign(area(q_xy)))))


def merged(sources, residuals):
    """Coincident samples (within 1e-9 of the scene) as one, with their mean residual."""
    keys = np.round(sources / 1e-9).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    mean = np.zeros((len(first), 2))
    np.add.at(mean, inverse.ravel(), residuals)
    return sources[first], mean / np.bincount(inverse.ravel())[:, None]


def wendland(sources, residuals, rho):
    """A Wendland C² RBF (compact, positive definite in 3-D) solved to interpolate."""
    sources, residuals = merged(sources, residuals)
    kernel = lambda d: np.where(d < 1, (1 - d) ** 4 * (4 * d + 1), 0.0)  # noqa: E731
    alpha = np.linalg.solve(kernel(cdist(sources, sources) / rho), residuals)
    return lambda points: kernel(cdist(points, sources) / rho) @ alpha


def thin_plate(sources, residuals, rho):
    sources, residuals = merged(sources, residuals)
    spline = RBFInterpolator(sources, residuals, kernel="thin_plate_spline")
    return spline


def frames(pairs, length, rho_rel):
    """Each sample's own eq. (1) as the nodal function instead of a constant residual:
    q = (q₄ + Σ a_k Q_k(p)) / (1 + Σ a_k), the same compact weights a_k."""
    systems = adjust_ordinates(coordinate_systems(pairs), cdist(*[coordinate_systems(pairs).model_P] * 2) / length)
    a_k = (np.einsum("ki,kj->kij", systems.drawing_x, systems.model_x)
           + np.einsum("ki,kj->kij", systems.drawing_y, systems.model_y))
    coefficients = np.concatenate([a_k.reshape(-1, 4), systems.drawing_xy - np.einsum("kij,kj->ki", a_k, systems.model_xy),
                                   np.ones((len(a_k), 1))], axis=1)
    lengths = marker_lengths(pairs) / length
    weights = np.where(np.isnan(lengths), 1.0, lengths / rho_rel)

    def warp(xy, P):
        q4 = warp_screen_points(xy, P, pairs, reference_length=length)
        with np.errstate(divide="ignore"):
            a = np.maximum((rho_rel * length) ** 2 / cdist(P, systems.model_P, "sqeuclidean") - 1.0, 0.0) ** 2
        hit = np.isinf(a)
        rows = hit.any(axis=1)
        a = np.where(rows[:, None], hit, a * weights)
        sums = a @ coefficients
        blended = np.einsum("nij,nj->ni", sums[:, :4].reshape(-1, 2, 2), xy) + sums[:, 4:6]
        background = np.where(rows, 0.0, 1.0)[:, None]
        return (background * q4 + blended) / (background + sums[:, 6:7])
    return warp


CANDIDATES = ("celtex (residuals)", "frames (eq. 1)", "wendland RBF", "thin-plate spline")


def scene(name, camera, mesh, curves, eye, st_periodic=(False, False)):
    """(name, camera, mesh, eye, pairs, dense model curves with their drawing polylines and
    whether each is an extra marker)."""
    pairs = [marker_pair(c, camera, d, st_periodic=st_periodic) for c, d in curves]
    dense = []
    for c, d in curves:
        xy = camera.project(c.P)[0]
        dense.append((xy, c.P, d(xy), c.closed, c.name.startswith("extra")))
    return name, camera, mesh, eye, pairs, dense


def st_line(a, b) -> np.ndarray:
    s = np.linspace(0.0, 1.0, DENSE)[:, None]
    return np.asarray(a, float) + s * (np.asarray(b, float) - np.asarray(a, float))


def ball_chords(camera, ends):
    """Extra markers on the ball: chords of its projected disc (ends in units of its radius),
    lifted onto the front of the sphere."""
    centre = camera.project(np.zeros((1, 3)))[0][0]
    radius = np.linalg.norm(camera.project(sphere_silhouette(BALL_EYE).P)[0] - centre, axis=1).mean()
    curves = []
    for k, (a, b) in enumerate(ends):
        xy = centre + radius * st_line(a, b)
        near, far = camera.unproject(xy, np.full(len(xy), 1.0)), camera.unproject(xy, np.full(len(xy), 2.0))
        ray = (far - near) / np.linalg.norm(far - near, axis=1, keepdims=True)
        closest = near + np.einsum("ij,ij->i", -near, ray)[:, None] * ray
        P = closest - np.sqrt(1.0 - np.sum(closest ** 2, axis=1))[:, None] * ray
        curves.append(Curve(f"extra {k}", P, sphere_st(P)))
    return curves


def scenes():
    camera = ball_camera()
    outline = [(sphere_silhouette(BALL_EYE), squash(camera))]
    chords = ball_chords(camera, (((-0.45, -0.3), (0.45, -0.3)), ((0.3, -0.05), (0.3, 0.5)),
                                  ((-0.5, 0.25), (-0.05, 0.45))))
    for n in (0, 1, 3):
        yield scene(f"ball squashed, {n} extra", camera, ball_mesh(), outline + [(c, squash(camera)) for c in chords[:n]],
                    BALL_EYE, st_periodic=(True, False))
    camera = carpet_camera()
    bent = lambda xy: bend(xy, camera)  # noqa: E731
    borders = [(c, bent) for c in carpet_curves()]

    def extras(*ends):
        return [Curve(f"extra {k}", carpet(*st_line(a, b).T), st_line(a, b)) for k, (a, b) in enumerate(ends)]

    apart = extras(((0.3, 0.2), (0.3, 0.8)), ((0.7, 0.2), (0.7, 0.8)), ((0.4, 0.5), (0.6, 0.55)))
    crossing = extras(((0.5, 0.15), (0.5, 0.85)), ((0.15, 0.3), (0.85, 0.3)), ((0.25, 0.6), (0.75, 0.8)))
    for n in (0, 1, 3):
        yield scene(f"carpet bent, {n} extra", camera, carpet_mesh(), borders + [(c, bent) for c in apart[:n]],
                    CARPET_EYE)
    # crossing extras: each pair's samples are uniform in its own arc length on the model and
    # on the drawing, so where two cross they ask the crossing point for two places up to
    # the bend's stretch apart; no warp can meet both
    yield scene("carpet bent, 3 extra crossing", camera, carpet_mesh(), borders + [(c, bent) for c in crossing],
                CARPET_EYE)
    pulls = [(6.0, 0.0), (0.0, -7.0), (5.0, 5.0)]
    off = [(c, (lambda shift: lambda xy: bent(xy) + shift)(np.array(s))) for c, s in zip(apart, pulls)]
    yield scene("carpet bent, 3 extra drawn 5-7 px off", camera, carpet_mesh(), borders + off, CARPET_EYE)


def edge_error(camera, mesh, q_xy, outline) -> float:
    """Mean distance (px) from the alpha = 0.5 contour of the mesh rendered at warped screen
    points ``q_xy`` (depths kept) to the ``outline`` points."""
    _, depth = camera.project(mesh.points)
    warped = TriMesh(camera.unproject(q_xy, depth), mesh.triangles, mesh.st, np.zeros(len(mesh.triangles), int),
                     np.arange(len(mesh.points)))
    rgba, _ = render_textured(TexturedMesh(warped, np.ones((2, 2, 3), np.float32)), camera)
    return float(cKDTree(outline).query(alpha_edge(rgba[..., 3]))[0].mean())


def _dense_polyline(points, closed, step=0.1):
    if closed:
        points = np.vstack([points, points[:1]])
    pieces = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        pieces.append(a + np.arange(1, n + 1)[:, None] / n * (b - a))
    return np.concatenate(pieces)


def measure(name, camera, mesh, eye, pairs, dense, candidates, rho_rel=0.25):
    length = mesh.diagonal
    xy = camera.project(mesh.points)[0]
    sources = np.concatenate([p.model_P for p in pairs])
    marker_xy = np.concatenate([p.model_xy for p in pairs])
    drawing = np.concatenate([p.drawing_xy for p in pairs])
    first = lambda a, b: warp_screen_points(a, b, pairs, reference_length=length)  # noqa: E731
    residuals = drawing - first(marker_xy, sources)
    outline = np.concatenate([_dense_polyline(target, closed) for _, _, target, closed, extra in dense if not extra])
    rho = rho_rel * length
    q4 = first(xy, mesh.points)

    def make(label):
        if label == "eq. (4) alone":
            return first
        if label == "celtex (residuals)":
            return lambda a, b: warp_screen_points(a, b, pairs, reference_length=length, exact=True,  # noqa: E731
                                                   exact_radius=rho_rel)
        if label == "frames (eq. 1)":
            return frames(pairs, length, rho_rel)
        field = {"wendland RBF": lambda: wendland(sources, residuals, rho),
                 "thin-plate spline": lambda: thin_plate(sources, residuals, rho)}[label]()
        return lambda a, b: first(a, b) + field(b)  # noqa: E731

    print(f"{name}: {len(mesh.points)} vertices, {len(sources)} marker samples, "
          f"largest residual of eq. (4) {np.linalg.norm(residuals, axis=1).max():.2f} px")
    print(f"  {'':<20} {'hit px':>9} {'curve':>7} {'max':>7} {'edge':>6} {'flips':>6} {'|δ| px':>7} {'ms':>6}")
    for label in ("eq. (4) alone", *candidates):
        try:
            start = time.process_time()
            warp = make(label)
            q = warp(xy, mesh.points)
            ms = (time.process_time() - start) * 1e3
        except np.linalg.LinAlgError as exc:
            print(f"  {label:<20} failed: {exc}")
            continue
        hit = np.linalg.norm(warp(marker_xy, sources) - drawing, axis=1).max()
        errors = [distance_to_polyline(warp(d_xy, P), target, closed) for d_xy, P, target, closed, _ in dense]
        errors = np.concatenate([e if closed else e[20:-20] for e, (_, _, _, closed, _) in zip(errors, dense)])
        print(f"  {label:<20} {hit:>9.2e} {errors.mean():>7.3f} {errors.max():>7.3f} "
              f"{edge_error(camera, mesh, q, outline):>6.2f} {flipped(camera, mesh, q, eye):>6d} "
              f"{np.abs(q - q4).max():>7.2f} {ms:>6.0f}", flush=True)


if __name__ == "__main__":
    all_scenes = list(scenes())
    for s in all_scenes:
        measure(*s, candidates=CANDIDATES)
        print()
    print("celtex's radius ρ (relative to the model's bounding-box diagonal), on the ball with 3 extra markers:")
    for rho_rel in (0.05, 0.1, 0.25, 0.5):
        measure(f"ρ = {rho_rel}", *all_scenes[2][1:], candidates=["celtex (residuals)"], rho_rel=rho_rel)
