"""Marker pairs for a ground-truth case: the drawing's markers, each with the model's curve through the same st.

For a case whose drawing is the model deformed in 3-D (bench/truth_cases.py), the drawing
markers are the deformed model's silhouettes and borders — found, fitted and ghostbusted by
celtex's own find_chains, fit_chain and ghostbust (§4.1–4.3) from its uv-image — and each
is paired with the curve on the *undeformed* model through the same st, lifted onto it by
surface_lift.lift_st (for a border, the model's own border; for a fold or a silhouette that
the crude model lacks there, the extra marker an artist would add by §6.3, lifted as the
warp node lifts one). Every method then gets the same, exact correspondences, so the
yardstick (bench/quality.py, bench/coherence.py) measures how each fills in between them.
"""

from __future__ import annotations

import numpy as np

from celtex.nodes.camera import Camera
from celtex.nodes.fit import fit_chain
from celtex.nodes.ghostbust import ghostbust
from celtex.nodes.mesh import TriMesh, border_labels
from celtex.nodes.silhouette import find_chains
from celtex.nodes.surface_lift import lift_st
from celtex.nodes.warp_equations import MarkerPairSamples
from celtex.nodes.warp_pairs import open_orientation, pair_samples_from_polylines

SAMPLES = 256  # per marker, the warp node's default


def truth_marker_pairs(model: TriMesh, deformed: TriMesh, truth: dict, camera: Camera,
                       periodic: tuple[bool, bool]) -> list[MarkerPairSamples]:
    """The pairs of the drawing ``truth`` (the uv-image of ``deformed``) and the ``model``."""
    chains = find_chains(truth, periodic=periodic, borders=border_labels(deformed))
    markers = ghostbust([fit_chain(c, periodic=periodic) for c in chains], periodic=periodic)
    pairs = []
    for k, marker in enumerate(markers):
        t = np.linspace(0.0, 1.0, 4 * SAMPLES, endpoint=not marker.closed)
        st = marker.evaluate_st(t)
        P = lift_st(model, st)
        xy, _ = camera.project(P)
        st[:, list(np.flatnonzero(periodic))] %= 1.0
        drawn = marker.evaluate(t)
        # the model curve is the drawing marker's own st curve: paired whole, as the warp node pairs an
        # extra marker (st:), its direction from where the drawn ends lie
        whole = None if marker.closed else open_orientation(xy, drawn, model_range=(0.0, 1.0))
        pairs.append(pair_samples_from_polylines(f"{marker.label}#{k}", xy, P, st, drawn, samples=SAMPLES,
                                                 closed=marker.closed, st_periodic=periodic, orientation=whole))
    return pairs
