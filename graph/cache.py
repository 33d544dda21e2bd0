"""The content-addressed, write-once cache (DESIGN.md, "The engine contract").

An entry is ``<cache>/<NodeType>/<key>.<output><ext>`` for each output, beside
``<key>.manifest.json`` — written last, it is the commit mark. Files are written to a
temporary name in the same folder, fsynced, made read-only (0444), then hard-linked into
place; ``os.link`` never replaces an existing file, so an entry, once there, is never
overwritten, a reader never sees half a file, a killed run leaves only temporary debris,
and any number of processes — farm workers on NFS too — may share one cache. An entry whose
files do not match its manifest (truncated, damaged) is moved aside and recomputed, never
returned. Temporaries carry their writer's id and ``celtex cache gc`` removes those whose
writer's lock is free (see :mod:`celtex.graph.writers`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import sqlite3
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from .writers import LOCKS, commit_lock, dead_writers, is_alive, temporaries_beside, writer_lock, writer_of

MANIFEST = ".manifest.json"
TMP_PREFIX = ".tmp-"
QUARANTINE = ".quarantine"
FILE_MODE = 0o444  # committed files are read-only: an entry is never edited in place


def sha256_file(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


@dataclass(frozen=True)
class Entry:
    """A committed cache entry: its output files by output name, and its manifest."""

    node_type: str
    key: str
    files: dict[str, Path]
    manifest: dict


class Cache:
    """A cache folder shared by every process that renders into it."""

    def __init__(self, root: Path, *, create: bool = True) -> None:
        self.root = Path(root)
        if create:
            self.root.mkdir(parents=True, exist_ok=True)
        self._verified: dict[tuple[str, str], Entry] = {}
        self._digests: FileDigests | None = None

    @property
    def digests(self) -> FileDigests:
        if self._digests is None:
            self._digests = FileDigests(self.root / "digests.sqlite")
        return self._digests

    @property
    def writer(self):
        """This process's :class:`~celtex.graph.writers.WriterLock` in this cache."""
        return writer_lock(self.root / LOCKS)

    def folder(self, node_type: str) -> Path:
        return self.root / node_type

    def manifest_path(self, node_type: str, key: str) -> Path:
        return self.folder(node_type) / f"{key}{MANIFEST}"

    def lookup(self, node_type: str, key: str) -> Entry | None:
        """The committed entry for ``key``, verified against its manifest; None if absent.

        A damaged entry (a file missing, or its size or digest differing from the manifest)
        is moved into ``.quarantine`` so that it is recomputed, and None is returned.
        """
        if (node_type, key) in self._verified:
            return self._verified[node_type, key]
        mpath = self.manifest_path(node_type, key)
        try:
            manifest = json.loads(mpath.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            self._quarantine(node_type, key)
            return None
        files: dict[str, Path] = {}
        for name, info in manifest.get("outputs", {}).items():
            path = self.folder(node_type) / info["file"]
            try:
                ok = path.stat().st_size == info["size"] and sha256_file(path) == info["sha256"]
            except OSError:
                ok = False
            if not ok:
                self._quarantine(node_type, key)
                return None
            files[name] = path
        entry = Entry(node_type, key, files, manifest)
        self._verified[node_type, key] = entry
        return entry

    def temp_path(self, node_type: str, key: str, output: str, extension: str) -> Path:
        """A fresh temporary file name in the entry's folder for a compute to write."""
        folder = self.folder(node_type)
        folder.mkdir(parents=True, exist_ok=True)
        return folder / f"{TMP_PREFIX}{self.writer.id}.{key}.{uuid.uuid4().hex[:8]}.{output}{extension}"

    def commit(self, node_type: str, key: str, written: dict[str, Path], ingredients: dict, *,
               messages: list[dict] | None = None) -> Entry:
        """Link the written temporary files into place, then write the manifest last.

        ``messages`` are the node's notes and warnings (graph/messages.py), kept in the
        manifest so that a later run finding the entry reports them again.

        If another process committed the same key first, its files stand (same key, same
        content) and the manifest describes what is actually on disk.
        """
        folder = self.folder(node_type)
        for name, tmp in written.items():
            if not tmp.exists():
                raise FileNotFoundError(f"the node did not write its output {name!r} ({tmp.name})")
        tmp = folder / f"{TMP_PREFIX}{self.writer.id}.{key}.{uuid.uuid4().hex[:8]}{MANIFEST}"
        with commit_lock(self.root / LOCKS):  # gc sweeps unmanifested files only between commits
            outputs = {}
            for name, part in written.items():
                final = folder / f"{key}.{name}{''.join(part.suffixes[-1:])}"
                _fsync(part)
                os.chmod(part, FILE_MODE)
                _link_once(part, final)
                part.unlink()
                outputs[name] = {"file": final.name, "size": final.stat().st_size, "sha256": sha256_file(final)}
            manifest = {"node_type": node_type, "key": key, "outputs": outputs, "ingredients": ingredients,
                        "messages": messages or [],
                        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                        "host": socket.gethostname(), "pid": os.getpid()}
            tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))
            _fsync(tmp)
            os.chmod(tmp, FILE_MODE)
            _link_once(tmp, self.manifest_path(node_type, key))
            tmp.unlink()
        _fsync_dir(folder)
        self._verified.pop((node_type, key), None)
        entry = self.lookup(node_type, key)
        if entry is None:
            raise RuntimeError(f"cache entry {node_type}/{key} failed verification right after its commit")
        return entry

    def discard(self, written: dict[str, Path]) -> None:
        """Remove a failed compute's temporary files."""
        for tmp in written.values():
            tmp.unlink(missing_ok=True)

    def _quarantine(self, node_type: str, key: str) -> None:
        """Move a damaged entry's files out of the way (rename is atomic; never deletes)."""
        dest = self.root / QUARANTINE / node_type / f"{key}.{uuid.uuid4().hex[:8]}"
        dest.mkdir(parents=True, exist_ok=True)
        for path in self.folder(node_type).glob(f"{key}.*"):
            try:
                path.rename(dest / path.name)
            except FileNotFoundError:
                pass

    # -- inspection and cleaning -------------------------------------------------------------

    def _node_folders(self) -> list[Path]:
        return sorted(p for p in self.root.iterdir() if p.is_dir() and not p.name.startswith("."))

    def entries(self):
        """Yield (node_type, key, manifest path) for every committed manifest."""
        for folder in self._node_folders():
            for mpath in sorted(folder.glob(f"*{MANIFEST}")):
                if not mpath.name.startswith(TMP_PREFIX):
                    yield folder.name, mpath.name[: -len(MANIFEST)], mpath

    def info(self) -> dict[str, dict[str, int]]:
        """Entries and bytes per node type."""
        stats: dict[str, dict[str, int]] = {}
        for folder in self._node_folders():
            files = [p for p in folder.iterdir() if not p.name.startswith(TMP_PREFIX)]
            stats[folder.name] = {"entries": sum(p.name.endswith(MANIFEST) for p in files),
                                  "bytes": sum(p.stat().st_size for p in files)}
        return stats

    def gc(self, *, older_than_days: float | None = None) -> dict[str, int]:
        """Delete the debris no running celtex holds, whatever its age: temporaries whose
        writer's lock is free (in the cache, and beside the outputs that writer was copying),
        entry files without a manifest (a commit cut short), the quarantine; and, with
        ``older_than_days``, entries not used for that long."""
        removed = {"temporary": 0, "orphans": 0, "quarantined": 0, "entries": 0}
        locks = self.root / LOCKS
        alive: dict[str, bool] = {}
        for folder in self._node_folders():
            for path in folder.glob(f"{TMP_PREFIX}*"):
                writer = writer_of(path.name, TMP_PREFIX)
                if not alive.setdefault(writer, is_alive(locks, writer)):
                    path.unlink(missing_ok=True)
                    removed["temporary"] += 1
        for writer, folders in dead_writers(locks):
            for folder in folders:
                for path in temporaries_beside(Path(folder), writer):
                    path.unlink(missing_ok=True)
                    removed["temporary"] += 1
        now = time.time()
        with commit_lock(locks, exclusive=True):  # no commit is half-way: unmanifested files are debris
            for folder in self._node_folders():
                committed = {p.name[: -len(MANIFEST)] for p in folder.glob(f"*{MANIFEST}") if not p.name.startswith(TMP_PREFIX)}
                for path in folder.iterdir():
                    if not path.name.startswith(TMP_PREFIX) and path.name.split(".")[0] not in committed:
                        path.unlink(missing_ok=True)
                        removed["orphans"] += 1
                if older_than_days is not None:
                    for key in committed:
                        mpath = folder / f"{key}{MANIFEST}"
                        if now - mpath.stat().st_atime > older_than_days * 86400:
                            mpath.unlink(missing_ok=True)  # uncommit first, then the files
                            for path in folder.glob(f"{key}.*"):
                                path.unlink(missing_ok=True)
                            removed["entries"] += 1
        quarantine = self.root / QUARANTINE
        if quarantine.exists():
            for path in sorted(quarantine.rglob("*"), reverse=True):
                if path.is_file():
                    removed["quarantined"] += 1
                    path.unlink()
                else:
                    path.rmdir()
        return removed


def _link_once(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except FileExistsError:
        pass  # committed by someone else first: write-once, theirs stands
    except OSError:
        # filesystems without hard links: an exclusive create keeps write-once semantics
        try:
            fd = os.open(dst, os.O_WRONLY | os.O_CREAT | os.O_EXCL, FILE_MODE)
        except FileExistsError:
            return
        with os.fdopen(fd, "wb") as out, open(src, "rb") as inp:
            shutil.copyfileobj(inp, out)
            out.flush()
            os.fsync(out.fileno())


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    try:
        _fsync(path)
    except OSError:
        pass


class FileDigests:
    """Content digests of external files, memoized by (path, size, mtime) in SQLite.

    Touching a file without changing it re-reads it once and finds the same digest, so
    nothing downstream recomputes; changing its content changes the digest.
    """

    def __init__(self, db_path: Path) -> None:
        self.db_path = db_path
        self._memo: dict[tuple[str, int, int], str] = {}

    def _connect(self) -> sqlite3.Connection | None:
        try:
            con = sqlite3.connect(self.db_path, timeout=30)
            con.execute("CREATE TABLE IF NOT EXISTS digests (path TEXT PRIMARY KEY, size INTEGER, mtime_ns INTEGER, sha256 TEXT)")
            return con
        except sqlite3.Error:
            return None  # a locked or unwritable database only costs a re-read

    def remember(self, path: Path, digest: str) -> None:
        """Record the digest of a file this process just wrote, so it is not read back."""
        con = self._connect()
        self._store(con, path, path.stat(), digest)
        if con is not None:
            con.close()

    def digest(self, path: Path) -> str:
        st = path.stat()
        memo_key = (str(path), st.st_size, st.st_mtime_ns)
        if memo_key in self._memo:
            return self._memo[memo_key]
        con = self._connect()
        digest = None
        if con is not None:
            try:
                row = con.execute("SELECT size, mtime_ns, sha256 FROM digests WHERE path = ?", (str(path),)).fetchone()
                if row and row[0] == st.st_size and row[1] == st.st_mtime_ns:
                    digest = row[2]
            except sqlite3.Error:
                pass
        if digest is None:
            digest = sha256_file(path)
            self._store(con, path, st, digest)
        if con is not None:
            con.close()
        self._memo[memo_key] = digest
        return digest

    def _store(self, con: sqlite3.Connection | None, path: Path, st: os.stat_result, digest: str) -> None:
        self._memo[str(path), st.st_size, st.st_mtime_ns] = digest
        if con is not None:
            try:
                with con:
                    con.execute("INSERT OR REPLACE INTO digests VALUES (?, ?, ?, ?)",
                                (str(path), st.st_size, st.st_mtime_ns, digest))
            except sqlite3.Error:
                pass
