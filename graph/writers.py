"""Who is writing into a cache: a lock per writing process, so that ``celtex cache gc`` tells
debris from work in progress by a lock, never by an age.

Every process that writes temporary files — cache entries being computed, deliverables
being copied beside the outputs — holds an exclusive ``flock`` on its own lock file
``<cache>/.locks/<id>.lock`` for as long as it lives, and names each temporary after ``<id>``.
The lock file also lists the output folders the process put temporaries in. The kernel
drops the lock when the process dies, however it dies (a clean exit also removes the file),
so a lock that can be taken belongs to a dead writer: its temporaries, in the cache and in
those folders, are debris. A temporary whose ``<id>`` has no lock file at all is debris too
(a writer's lock file is complete before its first temporary exists).

Committing an entry (linking its files and its manifest into place) holds a shared lock on
``<cache>/.locks/commits``; gc takes it exclusively to remove entry files without a
manifest, so it never mistakes a commit in progress for one a crash left half-done.

``flock`` is POSIX (Linux, macOS); on NFS, Linux maps it to byte-range locks, which the
server keeps across clients.
"""

from __future__ import annotations

import atexit
import json
import os
import socket
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import fcntl

LOCKS = ".locks"
COMMITS = "commits"
_BESIDE = ".celtex-"


class WriterLock:
    """This process's lock in a cache's ``.locks`` folder, taken on first use (one per process
    and folder: :func:`writer_lock`)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self._pid: int | None = None
        self._fd = -1
        self._id = ""
        self._folders: set[str] = set()

    @property
    def held(self) -> bool:
        return self._pid == os.getpid()

    @property
    def id(self) -> str:
        """The id temporaries are named with; takes the lock (again, in a forked child)."""
        if not self.held:
            self._acquire()
        return self._id

    def _acquire(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        while True:
            writer = uuid.uuid4().hex[:16]
            fresh = self.folder / f".{writer}.new"  # locked before it gets the name temporaries point at
            fd = os.open(fresh, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o664)
            fcntl.flock(fd, fcntl.LOCK_EX)
            os.write(fd, (json.dumps({"host": socket.gethostname(), "pid": os.getpid(),
                                      "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}) + "\n").encode())
            try:
                os.rename(fresh, self.folder / f"{writer}.lock")
                break
            except FileNotFoundError:  # a gc took it, unlocked, for a dead writer's: start again
                os.close(fd)
        self._id, self._pid, self._folders, self._fd = writer, os.getpid(), set(), fd
        atexit.register(self._release, os.getpid())

    def _release(self, pid: int) -> None:
        """At a clean exit: the lock file goes (a killed process leaves it to gc)."""
        if self._pid == pid == os.getpid():
            (self.folder / f"{self._id}.lock").unlink(missing_ok=True)
            os.close(self._fd)
            self._pid = None

    def note_folder(self, folder: Path) -> None:
        """Record, before the first temporary goes there, that this process writes in ``folder``."""
        if not self.held:
            self._acquire()
        name = os.path.abspath(folder)
        if name not in self._folders:
            os.write(self._fd, (name + "\n").encode())
            os.fsync(self._fd)
            self._folders.add(name)


_LOCKS: dict[str, WriterLock] = {}


def writer_lock(folder: Path) -> WriterLock:
    """The lock this process writes under in ``folder`` (a cache's ``.locks``)."""
    return _LOCKS.setdefault(os.path.realpath(folder), WriterLock(folder))


def temporary_beside(dest: Path, lock: WriterLock) -> Path:
    """A fresh hidden temporary name in ``dest``'s folder (``.<name>.celtex-<id>-<hex>``),
    its folder recorded in ``lock`` first, for a file to be renamed onto ``dest``."""
    lock.note_folder(dest.parent)
    return dest.with_name(f".{dest.name}{_BESIDE}{lock.id}-{uuid.uuid4().hex[:8]}")


def temporaries_beside(folder: Path, writer: str) -> list[Path]:
    """The temporaries ``writer`` left in ``folder`` (see :func:`temporary_beside`)."""
    return sorted(Path(folder).glob(f".*{_BESIDE}{writer}-*")) if Path(folder).is_dir() else []


def writer_of(name: str, prefix: str) -> str:
    """The writer id in a temporary's ``name`` (``<prefix><id>.<rest>``)."""
    return name[len(prefix):].split(".", 1)[0]


def is_alive(folder: Path, writer: str) -> bool:
    """Whether the writer ``writer`` holds its lock in ``folder`` now. Ask only after finding
    one of its temporaries: a writer's lock exists before its first temporary does."""
    own = writer_lock(folder)
    if own.held and own._id == writer:
        return True  # never test our own lock: closing a test descriptor may drop it (NFS)
    try:
        fd = _open(folder / f"{writer}.lock")
    except (FileNotFoundError, NotADirectoryError):
        return False
    try:
        return not _try_lock(fd)
    finally:
        os.close(fd)  # also releases the lock taken to test it


def dead_writers(folder: Path) -> Iterator[tuple[str, list[str]]]:
    """(id, the output folders it wrote in) for each lock no process holds, this one's
    aside. Each lock file is removed once the caller has cleaned up after its writer (when
    the iteration moves on), and stays locked by this gc meanwhile."""
    if not folder.is_dir():
        return
    own = writer_lock(folder)
    for path in sorted(folder.iterdir()):
        writer = path.name.lstrip(".").split(".", 1)[0]
        if path.suffix not in (".lock", ".new") or (own.held and own._id == writer):
            continue
        try:
            fd = _open(path)
        except FileNotFoundError:
            continue
        try:
            if _try_lock(fd):
                yield writer, path.read_text().splitlines()[1:]
                path.unlink(missing_ok=True)
        finally:
            os.close(fd)


def _open(path: Path, flags: int = 0) -> int:
    """Open a lock file for locking: read-write where allowed (NFS wants it for an exclusive
    lock), read-only where another user's umask left it so."""
    try:
        return os.open(path, os.O_RDWR | flags, 0o664)
    except PermissionError:
        return os.open(path, os.O_RDONLY)


def _try_lock(fd: int) -> bool:
    """Whether the lock on ``fd`` could be taken now (then its holder is gone); False when
    that cannot be proved (held, or a filesystem that refuses the attempt)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


@contextmanager
def commit_lock(folder: Path, *, exclusive: bool = False):
    """Shared while a writer commits an entry; exclusive while gc removes unmanifested files."""
    folder.mkdir(parents=True, exist_ok=True)
    fd = _open(folder / COMMITS, os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        yield
    finally:
        os.close(fd)
