"""Small things the ``celtex`` command says: its version, the cache precedence its help
states (and the code follows), and what ``--explain`` calls a change."""

import json
from importlib.metadata import version

from toy_shot import write_toy_shot

from celtex.graph.cli import main
from celtex.graph.history import explain_change
from celtex.graph.shot import load_shot


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"celtex {version('celtex')}"


def test_the_cache_folder_precedence_is_the_one_help_states(tmp_path, monkeypatch, capsys):
    shot = write_toy_shot(tmp_path / "s", frames=1)
    shot.write_text(shot.read_text().replace("uniform int2 resolution", "uniform asset cacheDir = @authored@\n    uniform int2 resolution"))
    assert main(["render", "--help"]) == 0
    assert "the first set of: this, $CELTEX_CACHE, the shot's cacheDir, .celtex/cache beside the shot" in \
        " ".join(capsys.readouterr().out.split())
    monkeypatch.delenv("CELTEX_CACHE", raising=False)
    assert load_shot(shot).cache_dir == shot.parent / "authored"
    monkeypatch.setenv("CELTEX_CACHE", str(tmp_path / "env"))
    assert load_shot(shot).cache_dir == tmp_path / "env"
    assert load_shot(shot, cache_dir=tmp_path / "flag").cache_dir == tmp_path / "flag"


def test_explain_compares_a_tuple_default_with_the_list_it_was_stored_as():
    # a colour default is a tuple in the declaration and comes back from the history as a list
    after = {"version": 1, "params": {"flat_colour": (0.8, 0.35, 0.1), "gain": 5.0}, "inputs": {}}
    before = json.loads(json.dumps({**after, "params": {**after["params"], "gain": 2.0}}))
    assert explain_change(before, after) == "inputs:gain 2.0 -> 5.0"
    assert explain_change(json.loads(json.dumps(after)), after) == "its cache entry was missing or damaged"
