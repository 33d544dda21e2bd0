"""The cache on its own (graph/cache.py): what a commit puts on disk, what a lookup verifies,
where a damaged entry goes, the write-once link on filesystems with and without hard links,
and the file digests' memo. The engine's use of it is tests/test_engine.py."""

import hashlib
import json
import os
import sqlite3
from pathlib import Path

import pytest

from celtex.graph import cache as cache_module
from celtex.graph.cache import FILE_MODE, MANIFEST, QUARANTINE, TMP_PREFIX, Cache, FileDigests, sha256_file

KEY, OTHER = "a" * 32, "b" * 32


def _written(cache: Cache, key: str, contents: dict[str, bytes]) -> dict[str, Path]:
    """Temporary files a compute wrote for ``key``: output name -> path (``.json`` each)."""
    written = {}
    for name, data in contents.items():
        path = cache.temp_path("toy", key, name, ".json")
        path.write_bytes(data)
        written[name] = path
    return written


def _commit(cache: Cache, key: str = KEY, contents: dict[str, bytes] | None = None, **kw):
    contents = contents or {"data": b'{"value": 1}', "log": b"two"}
    return cache.commit("toy", key, _written(cache, key, contents), {"type": "toy", "n": 1}, **kw)


def _no_hard_links(monkeypatch) -> None:
    """A filesystem without hard links (some network and FAT mounts): os.link fails."""
    def link(src, dst):
        raise PermissionError(1, "Operation not permitted", str(dst))
    monkeypatch.setattr(cache_module.os, "link", link)


# --- sha256_file ------------------------------------------------------------------------

@pytest.mark.parametrize("size", [0, 5, (1 << 20) + 3], ids=["empty", "small", "over-one-block"])
def test_sha256_file_is_the_digest_of_the_whole_content(tmp_path, size):
    data = bytes(range(256)) * (size // 256) + bytes(size % 256)
    path = tmp_path / "f"
    path.write_bytes(data)
    assert sha256_file(path) == hashlib.sha256(data).hexdigest()


# --- commit -------------------------------------------------------------------------------

def test_commit_links_each_output_under_its_key_read_only_and_writes_the_manifest_last(tmp_path):
    cache = Cache(tmp_path)
    entry = _commit(cache, messages=[{"level": "warning", "text": "w"}])
    folder = tmp_path / "toy"
    assert sorted(p.name for p in folder.iterdir()) == sorted([f"{KEY}.data.json", f"{KEY}.log.json", f"{KEY}{MANIFEST}"])
    assert entry.files == {"data": folder / f"{KEY}.data.json", "log": folder / f"{KEY}.log.json"}
    assert entry.files["data"].read_bytes() == b'{"value": 1}' and entry.files["log"].read_bytes() == b"two"
    for path in folder.iterdir():
        assert path.stat().st_mode & 0o777 == FILE_MODE, path.name
    manifest = json.loads((folder / f"{KEY}{MANIFEST}").read_text())
    assert manifest == entry.manifest
    assert manifest["node_type"] == "toy" and manifest["key"] == KEY
    assert manifest["ingredients"] == {"type": "toy", "n": 1}
    assert manifest["messages"] == [{"level": "warning", "text": "w"}]
    assert manifest["outputs"] == {
        "data": {"file": f"{KEY}.data.json", "size": 12, "sha256": hashlib.sha256(b'{"value": 1}').hexdigest()},
        "log": {"file": f"{KEY}.log.json", "size": 3, "sha256": hashlib.sha256(b"two").hexdigest()},
    }
    assert manifest["pid"] == os.getpid()


def test_commit_without_messages_records_an_empty_list(tmp_path):
    assert _commit(Cache(tmp_path)).manifest["messages"] == []


def test_commit_refuses_an_output_the_node_did_not_write_and_commits_nothing(tmp_path):
    cache = Cache(tmp_path)
    written = _written(cache, KEY, {"data": b"1"})
    written["log"] = cache.temp_path("toy", KEY, "log", ".json")  # never written
    with pytest.raises(FileNotFoundError, match="the node did not write its output 'log'"):
        cache.commit("toy", KEY, written, {})
    assert not list((tmp_path / "toy").glob(f"*{MANIFEST}")) and cache.lookup("toy", KEY) is None


def test_a_second_commit_of_a_key_leaves_the_first_and_its_manifest_describes_the_files_there(tmp_path):
    cache = Cache(tmp_path)
    first = _commit(cache, contents={"data": b"first"})
    again = Cache(tmp_path)  # another process, racing to the same key
    second = _commit(again, contents={"data": b"second, longer"})
    assert second.files["data"].read_bytes() == b"first"
    assert second.manifest["outputs"] == first.manifest["outputs"]  # the first's manifest stands
    assert not [p for p in (tmp_path / "toy").iterdir() if p.name.startswith(TMP_PREFIX)]  # temporaries gone


def test_commit_reverifies_a_key_this_process_had_verified(tmp_path):
    """A lookup remembers what it verified; a commit of that key (after the entry was
    quarantined, say) forgets it and verifies what is on disk now."""
    cache = Cache(tmp_path)
    _commit(cache, contents={"data": b"old"})
    assert cache.lookup("toy", KEY).files["data"].read_bytes() == b"old"
    cache._quarantine("toy", KEY)
    entry = _commit(cache, contents={"data": b"new!"})
    assert entry.manifest["outputs"]["data"]["size"] == 4
    assert cache.lookup("toy", KEY) is entry


# --- the write-once link ---------------------------------------------------------------------

def test_without_hard_links_a_commit_copies_each_file_exclusively_and_read_only(tmp_path, monkeypatch):
    _no_hard_links(monkeypatch)
    cache = Cache(tmp_path)
    big = bytes(range(256)) * 4097  # over one 1 MiB block
    entry = _commit(cache, contents={"data": big, "log": b"two"})
    assert entry.files["data"].read_bytes() == big and entry.files["log"].read_bytes() == b"two"
    for path in (tmp_path / "toy").iterdir():
        assert path.stat().st_mode & 0o777 == FILE_MODE, path.name
    assert not [p for p in (tmp_path / "toy").iterdir() if p.name.startswith(TMP_PREFIX)]
    assert Cache(tmp_path).lookup("toy", KEY) is not None


def test_without_hard_links_a_key_committed_first_by_another_stands(tmp_path, monkeypatch):
    _no_hard_links(monkeypatch)
    _commit(Cache(tmp_path), contents={"data": b"first"})
    second = _commit(Cache(tmp_path), contents={"data": b"second"})
    assert second.files["data"].read_bytes() == b"first"


# --- lookup and quarantine -------------------------------------------------------------------

def test_lookup_of_an_absent_key_is_none_and_moves_nothing(tmp_path):
    cache = Cache(tmp_path)
    _commit(cache)
    assert Cache(tmp_path).lookup("toy", OTHER) is None
    assert not (tmp_path / QUARANTINE).exists()


def test_lookup_verifies_a_fresh_process_s_entry_and_remembers_it(tmp_path):
    _commit(Cache(tmp_path))
    cache = Cache(tmp_path)
    entry = cache.lookup("toy", KEY)
    assert entry.files["data"].read_bytes() == b'{"value": 1}' and entry.key == KEY and entry.node_type == "toy"
    assert cache.lookup("toy", KEY) is entry


def _damage_file(folder: Path, name: str, data: bytes | None) -> None:
    path = folder / f"{KEY}.{name}.json"
    path.chmod(0o644)
    if data is None:
        path.unlink()
    else:
        path.write_bytes(data)


def _damage_manifest(folder: Path, text: str | None) -> None:
    path = folder / f"{KEY}{MANIFEST}"
    path.chmod(0o644)
    path.unlink()
    if text is None:
        path.mkdir()  # unreadable as a file (IsADirectoryError, an OSError)
    else:
        path.write_text(text)


DAMAGES = {
    "output-missing": lambda folder: _damage_file(folder, "log", None),
    "output-truncated": lambda folder: _damage_file(folder, "log", b"tw"),
    # same size, so only the digest tells: one sorting below the entry's (3660a7... < 3fc4cc...), one above (fc91bc...)
    "output-same-size-digest-below": lambda folder: _damage_file(folder, "log", b"twO"),
    "output-same-size-digest-above": lambda folder: _damage_file(folder, "log", b"tWo"),
    "first-output-same-size": lambda folder: _damage_file(folder, "data", b'{"value": 2}'),
    "manifest-not-json": lambda folder: _damage_manifest(folder, '{"outputs": '),
    "manifest-unreadable": lambda folder: _damage_manifest(folder, None),
}


@pytest.mark.parametrize("damage", DAMAGES)
def test_a_damaged_entry_is_moved_whole_into_quarantine_and_never_returned(tmp_path, damage):
    _commit(Cache(tmp_path), key=OTHER)  # an intact neighbour
    _commit(Cache(tmp_path))
    folder = tmp_path / "toy"
    before = {p.name for p in folder.glob(f"{KEY}.*")}
    DAMAGES[damage](folder)
    cache = Cache(tmp_path)
    assert cache.lookup("toy", KEY) is None
    assert not list(folder.glob(f"{KEY}.*"))  # every file of the entry moved aside ...
    (moved,) = (tmp_path / QUARANTINE / "toy").iterdir()
    assert moved.name.startswith(f"{KEY}.")
    assert {p.name for p in moved.iterdir()} == before - ({f"{KEY}.log.json"} if damage == "output-missing" else set())
    assert cache.lookup("toy", KEY) is None  # ... and not remembered as verified
    assert cache.lookup("toy", OTHER) is not None  # the neighbour untouched
    assert len(list(folder.glob(f"{OTHER}.*"))) == 3


def test_quarantine_skips_a_file_another_process_moved_first(tmp_path, monkeypatch):
    _commit(Cache(tmp_path))
    rename = Path.rename

    def racing(self, target):
        if self.name == f"{KEY}.data.json":
            raise FileNotFoundError(2, "No such file or directory", str(self))  # quarantined by the other
        return rename(self, target)

    monkeypatch.setattr(Path, "rename", racing)
    Cache(tmp_path)._quarantine("toy", KEY)
    (moved,) = (tmp_path / QUARANTINE / "toy").iterdir()
    assert sorted(p.name for p in moved.iterdir()) == sorted([f"{KEY}.log.json", f"{KEY}{MANIFEST}"])


# --- file digests ----------------------------------------------------------------------------

def _set_mtime(path: Path, mtime_ns: int) -> None:
    os.utime(path, ns=(mtime_ns, mtime_ns))


def test_file_digests_reread_a_file_whose_size_or_mtime_changed_and_trust_the_database_otherwise(tmp_path):
    """Each step is a fresh process (a new FileDigests) against the same database."""
    db, path = tmp_path / "digests.sqlite", tmp_path / "texture.png"
    path.write_bytes(b"one")
    mtime = path.stat().st_mtime_ns
    assert FileDigests(db).digest(path) == hashlib.sha256(b"one").hexdigest()
    # the database's row for the same (path, size, mtime) is trusted: no re-read
    with sqlite3.connect(db) as con:
        con.execute("UPDATE digests SET sha256 = 'remembered'")
    assert FileDigests(db).digest(path) == "remembered"
    # same size, the mtime later, then earlier, than the row's; then the size larger, then smaller
    for content, new_mtime in ((b"two", mtime + 10**9), (b"six", mtime), (b"three", mtime), (b"on", mtime)):
        path.write_bytes(content)
        _set_mtime(path, new_mtime)
        assert FileDigests(db).digest(path) == hashlib.sha256(content).hexdigest(), content


def test_file_digests_memoize_by_path_size_and_mtime_within_a_process(tmp_path):
    db, path = tmp_path / "digests.sqlite", tmp_path / "texture.png"
    path.write_bytes(b"one")
    mtime = path.stat().st_mtime_ns
    digests = FileDigests(db)
    assert digests.digest(path) == hashlib.sha256(b"one").hexdigest()
    db.unlink()
    path.write_bytes(b"two")
    _set_mtime(path, mtime)
    assert digests.digest(path) == hashlib.sha256(b"one").hexdigest()  # the memo, not the file
    _set_mtime(path, mtime + 1)
    assert digests.digest(path) == hashlib.sha256(b"two").hexdigest()


def test_file_digests_without_a_usable_database_only_cost_a_reread(tmp_path):
    path = tmp_path / "texture.png"
    path.write_bytes(b"one")
    nowhere = FileDigests(tmp_path / "no such folder" / "digests.sqlite")  # cannot be opened
    assert nowhere.digest(path) == hashlib.sha256(b"one").hexdigest()
    other = tmp_path / "other.sqlite"  # a database of another layout: the query fails
    with sqlite3.connect(other) as con:
        con.execute("CREATE TABLE digests (path TEXT PRIMARY KEY, digest TEXT)")
    assert FileDigests(other).digest(path) == hashlib.sha256(b"one").hexdigest()
