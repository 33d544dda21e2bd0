"""Toy node types for the engine's tests (the real stages are tested on their own).

Registered through ``CELTEX_NODE_MODULES=toy_nodes`` (with tests/ on PYTHONPATH), the same
way a studio adds node types without forking celtex.
"""

import json
import os
import time
from pathlib import Path

from celtex.graph.declare import Input, NodeType, Output, Param, WireKind
from celtex.graph.errors import BadInput


#: The toys' one wire kind: a JSON record with a "value".
NUMBER = WireKind("number", "json", "a JSON record holding a number")


def _read(paths):
    return [json.loads(Path(p).read_text()) for p in paths]


class ToySource(NodeType):
    name = "toy_source"
    version = 1
    doc = "A number, and optionally the text of a file."
    params = (
        Param("value", "float", 1.0, "the number"),
        Param("file", "asset", "", "a text file read by content"),
        Param("label", "token", "a", "a label", choices=("a", "b"), animatable=False),
    )
    outputs = (Output("data", NUMBER, "the number and the file's text"),)

    def compute(self, ctx):
        text = ""
        if ctx.params["file"]:
            path = Path(ctx.params["file"])
            if not path.exists():
                raise BadInput("file not found", file=str(path))
            text = path.read_text()
        ctx.output("data").write_text(json.dumps({"value": ctx.params["value"], "text": text}))


class ToyScale(NodeType):
    name = "toy_scale"
    version = 1
    doc = "Multiplies its input by a gain."
    inputs = (Input("src", NUMBER, "upstream number"),)
    params = (Param("gain", "float", 2.0, "the factor", range=(0.0, 100.0)),
              Param("count", "int", 1, "an integer", range=(0, 10)))
    outputs = (Output("data", NUMBER, "the product"),)

    def compute(self, ctx):
        (src,) = _read(ctx.inputs["src"])
        ctx.output("data").write_text(json.dumps({"value": src["value"] * ctx.params["gain"] * ctx.params["count"]}))


class ToySum(NodeType):
    name = "toy_sum"
    version = 1
    doc = "Sums its inputs; frame-varying (adds the frame number)."
    inputs = (Input("items", NUMBER, "numbers to add", multiple=True),)
    params = (Param("fail_frame", "int", -1, "raise on this frame (to test failures)"),
              Param("sleep", "float", 0.0, "seconds to sleep half-way through writing (to test kills)"),
              Param("hold", "string", "", "half-way through writing, announce this process in <hold>.<pid>.waiting "
                                          "and wait until the file <hold> exists (to kill a worker mid-write)"))
    outputs = (Output("data", NUMBER, "the sum"), Output("frame", NUMBER, "the frame"))
    frame_varying = True

    def compute(self, ctx):
        if ctx.frame == ctx.params["fail_frame"]:
            raise ValueError(f"toy failure on frame {ctx.frame:g}")
        total = sum(item["value"] for item in _read(ctx.inputs["items"])) + ctx.frame
        text = json.dumps({"value": total, "pad": "x" * 100000})
        with open(ctx.output("data"), "w") as f:
            f.write(text[: len(text) // 2])
            f.flush()
            time.sleep(ctx.params["sleep"])
            if ctx.params["hold"]:
                _hold(Path(ctx.params["hold"]))
            f.write(text[len(text) // 2:])
        ctx.output("frame").write_text(json.dumps({"frame": ctx.frame}))


class ToyTotal(NodeType):
    name = "toy_total"
    version = 1
    doc = "Once per shot: the sum of its input over the frames in the cache, and which frames."
    per_shot = True
    inputs = (Input("items", NUMBER, "one number a frame"),)
    params = (Param("offset", "float", 0.0, "added to the sum", animatable=False),)
    outputs = (Output("data", NUMBER, "the sum and the frames it is over"),)

    def compute(self, ctx):
        total = sum(item["value"] for item in _read(ctx.inputs["items"])) + ctx.params["offset"]
        ctx.output("data").write_text(json.dumps({"value": total, "frames": ctx.frames}))


class ToyPeek(NodeType):
    """Deliberately bad, and never registered: reads the Source node's value, a prim it does
    not declare, from the stage it is handed (tests/test_keys.py shows the check refuses it)."""

    name = "toy_peek"
    version = 1
    doc = "Reads /Graph/Source.inputs:value without declaring it."
    outputs = (Output("data", NUMBER, "the value it read"),)

    def stage(self, ctx):
        return ctx.stage()

    def compute(self, ctx):
        stage = self.stage(ctx)
        value = stage.GetPrimAtPath("/Graph/Source").GetAttribute("inputs:value").Get()
        ctx.output("data").write_text(json.dumps({"value": value}))


class ToyPeekAround(ToyPeek):
    """Worse, and never registered: opens the shot's layers again, around the masked stage."""

    name = "toy_peek_around"

    def stage(self, ctx):
        from pxr import Usd

        return Usd.Stage.Open(ctx.stage().GetRootLayer())


class ToyWarn(NodeType):
    name = "toy_warn"
    version = 1
    doc = "Passes its input on; warns (at a place, about a subject) when it exceeds a limit, and notes it."
    inputs = (Input("src", NUMBER, "upstream number"),)
    params = (Param("limit", "float", 15.0, "warn above this"),)
    outputs = (Output("data", NUMBER, "the same number"),)
    frame_varying = True

    def compute(self, ctx):
        (src,) = _read(ctx.inputs["src"])
        if src["value"] > ctx.params["limit"]:
            ctx.warn(f"value {src['value']:g} is above {ctx.params['limit']:g}", where=(12, 34.5), subject="dial")
        ctx.log(f"saw {src['value']:g}")
        ctx.output("data").write_text(json.dumps({"value": src["value"]}))


class ToyReport(NodeType):
    name = "toy_report"
    version = 1
    doc = "Reports its input, or, where the upstream failed, why (a fallible input, as the contact row's)."
    inputs = (Input("src", NUMBER, "upstream number", fallible=True),)
    outputs = (Output("data", NUMBER, "the number, or the upstream failures"),)

    def compute(self, ctx):
        values = [item["value"] for item in _read(ctx.inputs["src"])]
        ctx.output("data").write_text(json.dumps({"values": values, "failures": ctx.failures.get("src", [])}))
class ToyChange(NodeType):
    name = "toy_change"
    version = 1
    doc = "Its input at the frame before and after (an input read at another frame, as motion vectors do)."
    inputs = (Input("src", NUMBER, "the number at this frame"),
              Input("previous", NUMBER, "the same wire at the frame before", frame_offset=-1),
              Input("next", NUMBER, "the same wire at the frame after", frame_offset=1))
    outputs = (Output("data", NUMBER, "the three numbers (None outside the shot) and the change across them"),)

    def compute(self, ctx):
        values = {name: (_read(ctx.inputs[name])[0]["value"] if ctx.inputs[name] else None)
                  for name in ("previous", "src", "next")}
        ends = [values["previous"] if values["previous"] is not None else values["src"],
                values["next"] if values["next"] is not None else values["src"]]
        ctx.output("data").write_text(json.dumps({**values, "value": ends[1] - ends[0]}))


def _hold(gate: Path, timeout: float = 120.0) -> None:
    """Say which process is here, then wait for the gate to open (a file to appear)."""
    gate.with_name(f"{gate.name}.{os.getpid()}.waiting").touch()
    deadline = time.monotonic() + timeout
    while not gate.exists():
        if time.monotonic() > deadline:
            raise TimeoutError(f"the gate {gate} never opened")
        time.sleep(0.02)


def register(registry):
    for t in (ToySource, ToyScale, ToySum, ToyTotal, ToyWarn, ToyReport, ToyChange):
        registry.register(t)
