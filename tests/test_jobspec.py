"""Job specs for farm managers (issue 7): Open Job Description templates, valid under
openjd-model, one task per frame or batch covering every frame once, run locally with
openjd-cli's ``openjd run``; OpenCue job specs from pyoutline, their layers' commands run as a
render node would."""

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import openjd.model as openjd
import pytest
from test_engine import verify_cache
from toy_shot import write_toy_shot

from celtex.graph.cli import main
from celtex.graph.frames import parse_frames
from celtex.graph.jobspec import frame_ranges

BIN = Path(sys.executable).parent


def test_frame_ranges_are_runs_of_consecutive_frames():
    assert frame_ranges([9, 1, 2, 3, 7, 10]) == "1-3,7,9-10"
    assert frame_ranges([5]) == "5"


def tasks(template: dict) -> dict[str, list[list[str]]]:
    """Each step's tasks, as the command lines openjd-model expands them to."""
    job = openjd.create_job(job_template=openjd.decode_job_template(template=template), job_parameter_values={})
    out = {}
    for step in job.steps:
        args = step.script.actions.onRun.args
        out[step.name] = [[a.replace("{{Task.Param.Frame}}", str(p["Frame"].value) if "Frame" in p else "")
                           .replace("{{Task.Param.Frames}}", p["Frames"].value if "Frames" in p else "") for a in args]
                          for p in openjd.StepParameterSpaceIterator(space=step.parameterSpace)]
    return out


@pytest.mark.parametrize("batch", [None, 1, 3])
def test_template_is_valid_and_its_tasks_cover_every_frame_once(tmp_path, capsys, batch):
    shot = write_toy_shot(tmp_path / "s", frames=8)
    out = tmp_path / "job.json"
    assert main(["jobspec", str(shot), "--frames", "2-8", "-o", str(out), *(["--batch", str(batch)] if batch else [])]) == 0
    template = json.loads(out.read_text())
    steps = tasks(template)
    assert list(steps) == ["SharedStages", "Frames"]
    assert steps["Frames"] and all(t[1] == "{{Param.ShotFile}}" for ts in steps.values() for t in ts)
    if batch is None:  # celtex frame SHOT N, one frame a task
        assert all(t[0] == "frame" for ts in steps.values() for t in ts)
        rendered = [int(t[2]) for ts in steps.values() for t in ts]
    else:  # celtex render SHOT --frames A-B, `batch` frames a task
        assert all(t[0] == "render" and t[2] == "--frames" for ts in steps.values() for t in ts)
        chunks = [parse_frames(t[3]) for ts in steps.values() for t in ts]
        assert all(len(c) == batch for c in chunks[:-1]) and 1 <= len(chunks[-1]) <= batch
        rendered = [f for c in chunks for f in c]
    assert sorted(rendered) == list(range(2, 9)) and len(steps["SharedStages"]) == 1
    defaults = {p["name"]: p["default"] for p in template["parameterDefinitions"]}
    assert (out.parent / defaults["ShotFile"]).resolve() == shot.resolve()  # relative to the template


def test_bad_batch_is_a_usage_error(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "s", frames=2)
    assert main(["jobspec", str(shot), "--batch", "0"]) == 2
    assert "argument --batch: must be a whole number of 1 or more, not '0'" in capsys.readouterr().err


def test_openjd_cli_runs_the_template_and_renders_every_frame(tmp_path):
    shot = write_toy_shot(tmp_path / "s", frames=4)
    job = tmp_path / "job.json"
    assert main(["jobspec", str(shot), "--batch", "2", "-o", str(job)]) == 0
    run = subprocess.run([str(BIN / "openjd"), "run", str(job), "-p", f"Celtex={BIN / 'celtex'}"],
                         capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    for f in range(1, 5):
        assert json.loads((shot.parent / f"render/toy.{f:04d}.json").read_text())["value"] == 6 + 10 * f + f
    assert verify_cache(shot.parent / ".celtex/cache") == 1 + 1 + 4 + 4
    # the first step computed the stages that do not vary in time; the other task found them
    assert run.stdout.count("/Graph/Scale                     1 computed") == 1
    assert run.stdout.count("/Graph/Scale                     1 cached") == 1


def opencue_tasks(spec: str) -> dict[str, list[str]]:
    """Each layer's task commands, with the frame tokens filled in as OpenCue's dispatcher does
    for a chunk: ``#IFRAME#`` and ``#FRAME_START#`` its first frame, ``#FRAME_END#`` its last."""
    job = ET.fromstring(spec).find("job")
    out = {}
    for layer in job.find("layers"):
        frames, chunk = parse_frames(layer.findtext("range")), int(layer.findtext("chunk"))
        out[layer.get("name")] = [
            layer.findtext("cmd").replace("#IFRAME#", str(c[0])).replace("#FRAME_START#", str(c[0])).replace("#FRAME_END#", str(c[-1]))
            for c in (frames[i:i + chunk] for i in range(0, len(frames), chunk))]
    return out


@pytest.mark.parametrize("batch", [None, 2])
def test_opencue_spec_layers_cover_every_frame_once_and_its_commands_render_them(tmp_path, capsys, batch):
    shot = write_toy_shot(tmp_path / "s", frames=5)
    spec_file = tmp_path / "job.xml"
    extra = ["--batch", str(batch)] if batch else []
    assert main(["jobspec", str(shot), "--format", "opencue", "--show", "toys", "-o", str(spec_file), *extra]) == 0
    spec = ET.fromstring(spec_file.read_text())
    assert spec.findtext("show") == "toys"
    (depend,) = spec.find("depends")
    assert (depend.get("type"), depend.findtext("deplayer"), depend.findtext("onlayer")) == ("LAYER_ON_LAYER", "frames", "shared")
    commands = opencue_tasks(spec_file.read_text())
    assert len(commands["shared"]) == 1 and len(commands["frames"]) == (4 if batch is None else 2)
    for layer in ("shared", "frames"):  # as a render node would, the shared layer first
        for command in commands[layer]:
            command = command.replace("celtex ", f"{BIN / 'celtex'} ", 1)
            run = subprocess.run(command, shell=True, capture_output=True, text=True, timeout=120)
            assert run.returncode == 0, run.stderr
    for f in range(1, 6):
        assert json.loads((shot.parent / f"render/toy.{f:04d}.json").read_text())["value"] == 6 + 10 * f + f
    assert verify_cache(shot.parent / ".celtex/cache") == 1 + 1 + 5 + 5


def test_opencue_batches_need_a_contiguous_range(tmp_path, capsys):
    shot = write_toy_shot(tmp_path / "s", frames=5)
    assert main(["jobspec", str(shot), "--format", "opencue", "--frames", "1,2,4", "--batch", "2"]) == 2
    assert "--batch needs a contiguous range, not 1-2,4" in capsys.readouterr().err
