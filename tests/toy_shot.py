"""Writes a small shot as a USD layer stack for the engine's tests.

shot.usda (CeltexShot, frame range, output) sublayers graph.usda, whose graph is::

    Source --data--> Scale --data--> Sum --data--> output render/toy.####.json
    Source2 -------------------------^      `--data--> Total --> render/toy_total.json (per_shot=True)

``Total`` runs once per shot, over the frames whose ``Sum`` is in the cache. With
``neighbours=True``, ``Change`` reads ``Source2`` at the frame, the frame before and the frame
after (inputs read at another frame), delivered as render/toy_change.####.json.
"""

from pathlib import Path

SHOT = """#usda 1.0
(
    startTimeCode = 1
    endTimeCode = {end}
    subLayers = [@./graph.usda@]
)

def CeltexShot "Shot"
{{
    uniform int2 resolution = (64, 48)
    def CeltexOutput "Result"
    {{
        uniform string path = "render/toy.####.json"
        rel source = </Graph/Sum.outputs:data>
    }}{total_output}{change_output}
}}
"""

CHANGE_OUTPUT = """
    def CeltexOutput "Change"
    {
        uniform string path = "render/toy_change.####.json"
        rel source = </Graph/Change.outputs:data>
    }"""

CHANGE_NODE = """    def "Change"
    {
        uniform int node:typeVersion = 1
        uniform token node:type = "toy_change"
        token inputs:src.connect = </Graph/Source2.outputs:data>
        token inputs:previous.connect = </Graph/Source2.outputs:data>
        token inputs:next.connect = </Graph/Source2.outputs:data>
        token outputs:data
    }
"""

TOTAL_OUTPUT = """
    def CeltexOutput "Total"
    {
        uniform string path = "render/toy_total.json"
        rel source = </Graph/Total.outputs:data>
    }"""

TOTAL_NODE = """    def "Total"
    {
        uniform int node:typeVersion = 1
        uniform token node:type = "toy_total"
        token inputs:items.connect = </Graph/Sum.outputs:data>
        token outputs:data
    }
"""

GRAPH = """#usda 1.0

def Scope "Graph"
{{
    def "Source"
    {{
        uniform int node:typeVersion = 1
        uniform token node:type = "toy_source"
        float inputs:value = 3
        asset inputs:file = @data/in.txt@
        token outputs:data
    }}
    def "Source2"
    {{
        uniform int node:typeVersion = 1
        uniform token node:type = "toy_source"
        float inputs:value.timeSamples = {{ {samples} }}
        token outputs:data
    }}
    def "Scale"
    {{
        uniform int node:typeVersion = 1
        uniform token node:type = "toy_scale"
        token inputs:src.connect = </Graph/Source.outputs:data>
        float inputs:gain = 2
        token outputs:data
    }}
    def "Sum"
    {{
        uniform int node:typeVersion = 1
        uniform token node:type = "toy_sum"
        token inputs:items.connect = [</Graph/Scale.outputs:data>, </Graph/Source2.outputs:data>]
        int inputs:fail_frame = {fail_frame}
        float inputs:sleep = {sleep}
        string inputs:hold = "{hold}"
        token outputs:data
        token outputs:frame
    }}
{total_node}{change_node}}}
"""


def write_toy_shot(folder: Path, *, frames: int = 4, fail_frame: int = -1, sleep: float = 0.0, hold: str = "",
                   samples: dict[int, float] | None = None, per_shot: bool = False, neighbours: bool = False) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "data").mkdir(exist_ok=True)
    (folder / "data" / "in.txt").write_text("hello")
    samples = samples or {f: 10.0 * f for f in range(1, frames + 1)}
    text = ", ".join(f"{f}: {v}" for f, v in sorted(samples.items()))
    (folder / "graph.usda").write_text(GRAPH.format(samples=text, fail_frame=fail_frame, sleep=sleep, hold=hold,
                                                    total_node=TOTAL_NODE if per_shot else "",
                                                    change_node=CHANGE_NODE if neighbours else ""))
    (folder / "shot.usda").write_text(SHOT.format(end=frames, total_output=TOTAL_OUTPUT if per_shot else "",
                                                  change_output=CHANGE_OUTPUT if neighbours else ""))
    return folder / "shot.usda"
