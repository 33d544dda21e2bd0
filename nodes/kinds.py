"""What travels on celtex's wires: one :class:`~celtex.graph.declare.WireKind` per kind of
file a stage writes, named after the paper's concepts, each with its written contract in
``schemas/files/``.

A node declares the kind of each output and the kinds each input takes; the shot loader
refuses a wire between kinds that do not match (silhouette chains into the warp's model
markers, say, though both are USD layers). A studio's node types may take and make these
kinds by importing them, or declare kinds of their own.
"""

from __future__ import annotations

from celtex.graph.declare import WireKind

INK = WireKind("ink", "exr", "the drawing's ink matte: premultiplied ink colour and coverage, ACEScg (scan.md)")
UV_IMAGE = WireKind("uv_image", "exr", "the uv-image: u, v, id, Z, P and face passes of a model (§4.1, uv_render.md)")
CHAINS = WireKind("chains", "usd", "linear BasisCurves of a uv-image's silhouettes and borders (§4.1, markers.md)")
TRACES = WireKind("traces", "usd", "linear BasisCurves of strokes snapped to the ink (§4.4, markers.md)")
MARKERS = WireKind("markers", "usd", "fitted marker curves, cubic B-splines as NurbsCurves (§4.2, markers.md)")
MESH_OVER = WireKind("mesh_over", "usd", "an over of the model mesh's points: the warped model (§5, warp.md)")
BEAUTY = WireKind("beauty", "exr", "a rendered layer: premultiplied ACEScg RGBA and Z depth (§3e, render.md)")
STMAP = WireKind("stmap", "exr", "texture coordinates per pixel for a compositor's STMap: R = s, G = t, A = coverage (stmap.md)")
AOVS = WireKind("aovs", "exr", "the warped model's data passes: A, Z, N, P in camera space, st, id (aovs.md)")
MOTION_VECTORS = WireKind("motion_vectors", "exr", "the warped model's motion to the frames before and after, in pixels: "
                          "forward.u/v, backward.u/v, A = coverage (motion_vectors.md)")
SHADING = WireKind("shading", "exr", "diffuse, highlight and shadow passes of the warped model under a light (§9.1, shade.md)")
TEXTURE = WireKind("texture", "exr", "a texture map acquired from a photograph: straight ACEScg RGB, A = seen (§9.3, acquire.md)")
FRAME = WireKind("frame", "exr", "the finished frame: premultiplied ACEScg RGBA (§3f, composite.md)")
PREVIEW = WireKind("preview", "png", "display code values of an image through an OCIO display and view (composite.md)")
CONTACT_ROW = WireKind("contact_row", "png", "one frame's row of a contact sheet")
CONTACT_SHEET = WireKind("contact_sheet", "png", "a shot's contact sheet: its frames' rows, top to bottom")
