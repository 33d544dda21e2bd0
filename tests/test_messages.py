"""Node warnings and notes reach the user: in the render summary, in the cache manifest, again
from the cache on a second run, and in ``celtex messages`` (DESIGN.md: warnings are shown).

A toy node (tests/toy_nodes.py, ``toy_warn``) warns, at a place and about a subject, on the
frames where its input exceeds a limit, and notes what it saw on every frame.
"""

import json
from pathlib import Path

import pytest

from celtex.graph.cache import MANIFEST
from celtex.graph.cli import main
from celtex.graph.messages import Message, format_message

SHOT = """#usda 1.0
(
    startTimeCode = 1
    endTimeCode = 3
)

def CeltexShot "Shot"
{
    uniform int2 resolution = (64, 48)
    def CeltexOutput "Result"
    {
        uniform string path = "render/warned.####.json"
        rel source = </Graph/Warn.outputs:data>
    }
}

def Scope "Graph"
{
    def "Source"
    {
        uniform token node:type = "toy_source"
        uniform int node:typeVersion = 1
        float inputs:value.timeSamples = { 1: 10, 2: 20, 3: 30 }
        token outputs:data
    }
    def "Warn"
    {
        uniform token node:type = "toy_warn"
        uniform int node:typeVersion = 1
        token inputs:src.connect = </Graph/Source.outputs:data>
        float inputs:limit = 15
        token outputs:data
    }
}
"""

WARNING_2 = "warning  /Graph/Warn  frame 2  'dial' at (12.0, 34.5): value 20 is above 15"
WARNING_3 = "warning  /Graph/Warn  frame 3  'dial' at (12.0, 34.5): value 30 is above 15"


@pytest.fixture
def shot(tmp_path) -> Path:
    path = tmp_path / "shot" / "shot.usda"
    path.parent.mkdir()
    path.write_text(SHOT)
    return path


def render(shot: Path, capsys) -> str:
    capsys.readouterr()
    assert main(["render", str(shot), "--quiet"]) == 0
    return capsys.readouterr().out


def test_a_warning_is_in_the_summary_the_manifest_a_cached_run_and_celtex_messages(shot, capsys):
    first = render(shot, capsys)
    assert "messages: 2 warnings, 3 notes" in first
    assert WARNING_2 in first and WARNING_3 in first
    assert "note     /Graph/Warn  frame 1: saw 10" in first
    assert "frame 1  'dial'" not in first  # below the limit there: no warning

    manifests = [json.loads(p.read_text()) for p in (shot.parent / ".celtex" / "cache" / "toy_warn").glob(f"*{MANIFEST}")]
    assert len(manifests) == 3
    warned = [m["messages"] for m in manifests if any(x["level"] == "warning" for x in m["messages"])]
    assert sorted(ms[0]["text"] for ms in warned) == ["value 20 is above 15", "value 30 is above 15"]
    assert all(ms[0] == {"level": "warning", "text": ms[0]["text"], "where": [12.0, 34.5], "subject": "dial"}
               for ms in warned)

    second = render(shot, capsys)
    assert "/Graph/Warn" in second and "3 cached" in second and "computed" not in second
    assert WARNING_2 in second and WARNING_3 in second

    capsys.readouterr()
    assert main(["messages", str(shot)]) == 0
    listed = capsys.readouterr().out
    assert WARNING_2 in listed and WARNING_3 in listed and "frame 1: saw 10" in listed
    assert main(["messages", str(shot), "--frames", "1"]) == 0
    only_first = capsys.readouterr().out
    assert "saw 10" in only_first and "warning" not in only_first.replace("0 warnings", "")


def test_messages_of_frames_not_rendered_say_so(shot, capsys):
    assert main(["messages", str(shot), "--frames", "2"]) == 0
    captured = capsys.readouterr()
    assert "no messages" in captured.out
    assert "2 of 2 tasks of these frames are not in the cache" in captured.err
    assert main(["messages", str(shot), "--frames", "7"]) == 2
    assert "outside the shot's range 1-3" in capsys.readouterr().err


def test_a_message_without_place_or_subject_reads_plainly_and_round_trips():
    plain = Message("note", "dropped a chain of 3 points")
    assert format_message("/Graph/FitModel", 4, plain) == "note     /Graph/FitModel  frame 4: dropped a chain of 3 points"
    placed = Message("warning", "kink", where=(1, 2.25), subject="outline")
    assert Message.from_json(json.loads(json.dumps(placed.to_json()))) == placed
    with pytest.raises(ValueError, match="level"):
        Message("error", "no such level")


def test_warnings_travel_back_from_worker_processes(shot, capsys):
    capsys.readouterr()
    assert main(["render", str(shot), "--quiet", "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert WARNING_2 in out and WARNING_3 in out
