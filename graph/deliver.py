"""Deliverables: a cache entry's file copied out to an output path, as a file of its own.

DESIGN.md, "The artist's work is sacred". An output is never a link to a cache entry (an
edit to a delivered frame must not edit the cache, and ``os.replace`` between two links to
one file does nothing, which left hidden temporaries behind). It is a copy — a reflink where
the filesystem shares blocks (``FICLONE``: Btrfs, XFS, OCFS2; ``copy_file_range`` lets NFS 4.2
and others copy on the server), else a plain copy — written to a hidden temporary in the
output's folder, fsynced and renamed onto the output, so a reader sees the old file or the
new one, never half of one. An output that already holds the entry's bytes is left alone.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import sys
from pathlib import Path

from .cache import FileDigests
from .containment import can_coincide
from .writers import WriterLock, temporary_beside

#: linux/fs.h: _IOW(0x94, 9, int)
FICLONE = 0x40049409


def deliver(source: Path, digest: str, dest: Path, lock: WriterLock, digests: FileDigests) -> bool:
    """Make ``dest`` a file of its own holding ``source``'s bytes (SHA-256 ``digest``); returns
    whether it was written (False: it held them already). No temporary survives an error."""
    if _holds(dest, source, digest, digests):
        return False
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_beside(dest, lock)
    try:
        with open(source, "rb") as src, open(tmp, "xb") as out:
            clone(src.fileno(), out.fileno())
            os.fsync(out.fileno())
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)
    digests.remember(dest, digest)
    return True


def _holds(dest: Path, source: Path, digest: str, digests: FileDigests) -> bool:
    """``dest`` is a regular file, not ``source`` itself under another name (a hard link from
    an older celtex), of the same size and content: compared by size, then by digest
    (memoized by path, size and mtime, so an unchanged output is not read again)."""
    try:
        st, src = os.lstat(dest), os.stat(source)
    except FileNotFoundError:
        return False
    if not stat.S_ISREG(st.st_mode) or (st.st_dev, st.st_ino) == (src.st_dev, src.st_ino) or st.st_size != src.st_size:
        return False
    return digests.digest(dest) == digest


def clone(src: int, dst: int) -> None:
    """Copy the open file ``src`` into the empty open file ``dst``: a reflink if the
    filesystem can, else ``copy_file_range`` (in the kernel), else read and write."""
    if sys.platform.startswith("linux"):
        import fcntl

        try:
            fcntl.ioctl(dst, FICLONE, src)
            return
        except OSError:
            pass  # another filesystem, or across filesystems
    if hasattr(os, "copy_file_range"):
        try:
            while os.copy_file_range(src, dst, 1 << 30):
                pass
            return
        except OSError:
            os.lseek(src, 0, os.SEEK_SET)
            os.ftruncate(dst, 0)
            os.lseek(dst, 0, os.SEEK_SET)
    with open(src, "rb", closefd=False) as inp, open(dst, "wb", closefd=False) as out:
        shutil.copyfileobj(inp, out, 1 << 20)


#: The hidden link an older celtex left beside an output (``.ball.0001.exr.1f2e3d4c``) each
#: time os.replace found both names linked to one file.
_OLD_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[0-9a-f]{8}$")


def old_temporaries(shot, out_dir: Path | None = None) -> list[Path]:
    """The hidden links older celtex versions left beside ``shot``'s frame outputs (under the
    output root ``out_dir``): no running celtex writes such names any more."""
    found = set()
    for out in shot.outputs:
        pattern = os.path.normpath(shot.output_root(out_dir) / out.path)
        folder = Path(pattern).parent  # a folder named by a frame number is not looked into
        if folder.is_dir():
            found |= {p for p in folder.iterdir()
                      if (m := _OLD_TEMPORARY.match(p.name)) and can_coincide(str(folder / m["name"]), pattern)}
    return sorted(found)
