"""Upgrades of celtex's own node types: each rewrites what a shot authored for one version
into the next version's form (:mod:`celtex.graph.upgrade`, as OpenTimelineIO's schema upgrade
functions), so that a shot written by an older celtex renders as it did.

A version step not listed here changed no authored opinion (contact_row v3, a filtered
resize; v4, selector labels and fallible inputs; silhouette v3, poles on the outline; warp
v3, open pairs oriented and cut by where their strokes' ends lie; composite v3, the shaded
mode, whose parameters default to v2's unlit frame; shade v2, the passes reach the render's
covered edge): its
number is all that changes. Each
function writes the form of the version it upgrades to, frozen here: it never follows later
edits of the node classes.
"""

from __future__ import annotations

from celtex.graph.upgrade import (
    add_output, connect, define_node, move_inputs, remove_property, retarget)


def _preview_of(composite):
    """The preview node split off a composite, named as the standard graph names it:
    ``Composite`` -> ``Preview``, any other ``Name`` -> ``NamePreview``."""
    return composite.GetParentPath().AppendChild("Preview" if composite.name == "Composite" else composite.name + "Preview")


def _sheet_of(row):
    """The contact_sheet node beside a contact row: ``ContactRow`` -> ``ContactSheet``, any
    other ``Name`` -> ``NameSheet``."""
    return row.GetParentPath().AppendChild("ContactSheet" if row.name == "ContactRow" else row.name + "Sheet")


def composite_1_to_2(spec) -> None:
    """composite v1 -> v2: the 8-bit preview left the composite for a preview node of its own
    (PreviewNode), so a preview parameter no longer re-keys the scene-linear frame. A layer
    that defines the composite defines the preview node beside it, fed the frame; the display
    and view a layer authors on the composite move to the preview node there."""
    from pxr import Sdf

    preview = _preview_of(spec.path)
    if spec.specifier == Sdf.SpecifierDef:
        node = define_node(spec.layer, preview, "preview", 1, "CeltexPreview")
        connect(node, "image", spec.path.AppendProperty("outputs:frame"))
        add_output(node, "preview")
    remove_property(spec, "outputs:preview")
    move_inputs(spec, ("display", "view"), preview, "preview", 1)


def composite_outputs_1_to_2(output, composite) -> None:
    """composite v1 -> v2: a CeltexOutput of the composite's ``outputs:preview`` delivers the
    preview node's instead."""
    retarget(output, "source", composite.AppendProperty("outputs:preview"),
             _preview_of(composite).AppendProperty("outputs:preview"))


def contact_row_2_to_3(spec) -> None:
    """contact_row v2 -> v3: the contact sheet is stacked by a contact_sheet node that runs
    once per shot, no longer by the engine from a CeltexOutput's ``sheet``. A layer that
    defines the contact row defines the contact_sheet node beside it, fed the rows, as the
    standard graph does."""
    from pxr import Sdf

    if spec.specifier == Sdf.SpecifierDef:
        node = define_node(spec.layer, _sheet_of(spec.path), "contact_sheet", 1, "CeltexContactSheet")
        connect(node, "rows", spec.path.AppendProperty("outputs:row"))
        add_output(node, "sheet")


def contact_row_outputs_2_to_3(output, row) -> None:
    """contact_row v2 -> v3: a CeltexOutput with a ``sheet`` becomes the output of the
    contact_sheet node's sheet, written where ``sheet`` said (a string path, as outputs are
    now). Its frame-numbered rows are no longer delivered, as in the standard form: they stay
    in the cache, and the sheet is made from them."""
    from pxr import Sdf

    sheet = output.properties.get("sheet")
    if sheet is None:
        return
    value = sheet.default if sheet.HasDefaultValue() else None
    output.RemoveProperty(sheet)
    if value is None:  # declared, never set: there was no sheet
        return
    remove_property(output, "path")
    path = Sdf.AttributeSpec(output, "path", Sdf.ValueTypeNames.String, Sdf.VariabilityUniform)
    path.default = value.path if isinstance(value, Sdf.AssetPath) else str(value)
    source = output.relationships.get("source") or Sdf.RelationshipSpec(output, "source", False)
    source.targetPathList.ClearEditsAndMakeExplicit()
    source.targetPathList.explicitItems = [_sheet_of(row).AppendProperty("outputs:sheet")]


def scan_1_to_2(spec) -> None:
    """scan v1 -> v2: the levels became automatic (measured on the scan, after a flat field
    takes out the paper's light). A layer that set ``black_point`` or ``white_point`` chose its
    levels by hand: it keeps them (``levels = "manual"``) and, as v1 had none, no flat field."""
    from pxr import Sdf

    if not any(f"inputs:{name}" in spec.properties for name in ("black_point", "white_point")):
        return
    for name, type_name, value in (("levels", Sdf.ValueTypeNames.Token, "manual"),
                                   ("flat_field", Sdf.ValueTypeNames.Bool, False)):
        if f"inputs:{name}" not in spec.properties:
            Sdf.AttributeSpec(spec, f"inputs:{name}", type_name).default = value


def warp_1_to_2(spec) -> None:
    """warp v1 -> v2: v2 is exact at the markers by default (``inputs:exact``, nodes/warp_exact.py);
    an opinion written for v1 says ``exact = false`` where it says nothing, so a shot renders
    as it did until its author turns the correction on."""
    from pxr import Sdf

    if "inputs:exact" not in spec.properties:
        Sdf.AttributeSpec(spec, "inputs:exact", Sdf.ValueTypeNames.Bool).default = False


def render_1_to_2(spec) -> None:
    """render v1 -> v2: the texture's colour space is read from the file by default (``auto``)
    and each axis has a wrap mode (``auto``: repeat on a periodic axis, clamp otherwise). v1
    converted from sRGB unless told otherwise and repeated both axes: an opinion written for
    v1 says so where it says nothing, so a shot renders as it did."""
    from pxr import Sdf

    for name, value in (("texture_colourspace", "sRGB Encoded Rec.709 (sRGB)"), ("wrap_u", "repeat"),
                        ("wrap_v", "repeat")):
        if f"inputs:{name}" not in spec.properties:
            kind = Sdf.ValueTypeNames.String if name == "texture_colourspace" else Sdf.ValueTypeNames.Token
            Sdf.AttributeSpec(spec, f"inputs:{name}", kind).default = value


def register(registry) -> None:
    """Register the upgrades of celtex's node types (called from :func:`celtex.nodes.register`)."""
    registry.register_upgrade("scan", 1, scan_1_to_2)
    registry.register_upgrade("warp", 1, warp_1_to_2)
    registry.register_upgrade("render", 1, render_1_to_2)
    registry.register_upgrade("composite", 1, composite_1_to_2)
    registry.register_output_upgrade("composite", 1, composite_outputs_1_to_2)
    registry.register_upgrade("contact_row", 2, contact_row_2_to_3)
    registry.register_output_upgrade("contact_row", 2, contact_row_outputs_2_to_3)
