"""A fallible input: its node still runs where the upstream failed, is told why, and its
result is cached apart from the full one (the contact row of a frame whose warp failed)."""

import json
import re
from pathlib import Path

import pytest

from celtex.graph.cli import main

SHOT = """#usda 1.0
(
    startTimeCode = 1
    endTimeCode = 3
)

def CeltexShot "Shot"
{{
    uniform int2 resolution = (64, 48)
    def CeltexOutput "Result"
    {{
        uniform string path = "render/report.####.json"
        rel source = </Graph/Report.outputs:data>
    }}
}}

def Scope "Graph"
{{
    def "Source"
    {{
        uniform token node:type = "toy_source"
        uniform int node:typeVersion = 1
        float inputs:value = 3
        token outputs:data
    }}
    def "Sum"
    {{
        uniform token node:type = "toy_sum"
        uniform int node:typeVersion = 1
        token inputs:items.connect = [</Graph/Source.outputs:data>]
        int inputs:fail_frame = {fail_frame}
        token outputs:data
    }}
    def "Report"
    {{
        uniform token node:type = "toy_report"
        uniform int node:typeVersion = 1
        token inputs:src.connect = </Graph/Sum.outputs:data>
        token outputs:data
    }}
}}
"""


def write(folder: Path, fail_frame: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "shot.usda").write_text(SHOT.format(fail_frame=fail_frame))
    return folder / "shot.usda"


def reports(shot: Path) -> dict[int, dict]:
    return {f: json.loads((shot.parent / "render" / f"report.{f:04d}.json").read_text()) for f in (1, 2, 3)}


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_fallible_input_runs_its_node_with_the_failure_and_never_passes_for_the_full_result(tmp_path, capsys, workers):
    shot = write(tmp_path / "shot", fail_frame=2)
    assert main(["render", str(shot), "--quiet", "--workers", workers]) == 1  # the frame's failure still counts
    out = capsys.readouterr().out
    assert re.search(r"/Graph/Sum +2 computed, 1 failed", out) and re.search(r"/Graph/Report +3 computed", out), out
    got = reports(shot)
    assert got[1] == {"values": [4.0], "failures": []} and got[3] == {"values": [6.0], "failures": []}
    assert got[2]["values"] == [] and len(got[2]["failures"]) == 1
    assert "node /Graph/Sum (toy_sum) failed at frame 2" in got[2]["failures"][0]
    assert "toy failure on frame 2" in got[2]["failures"][0]

    assert main(["render", str(shot), "--quiet", "--workers", workers]) == 1
    assert re.search(r"/Graph/Report +3 cached", capsys.readouterr().out)  # the same failure: found again

    write(tmp_path / "shot", fail_frame=-1)  # fixed: frame 2's report is made again, in full
    assert main(["render", str(shot), "--quiet", "--workers", workers]) == 0
    assert reports(shot)[2] == {"values": [5.0], "failures": []}
