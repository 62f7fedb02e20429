"""Crash-safe edits of an existing unified file: edit a copy, then atomically rename it over the original.

HDF5 has no journal: a process killed while it modifies a file in place can leave the file unreadable. So an
edit goes to a copy at a temporary name, is flushed to disk, and replaces the original with `os.replace`
(atomic on POSIX): a reader sees the old file or the new one, never a half-written one. On copy-on-write
file systems (btrfs, XFS) the copy is a reflink and costs almost nothing; elsewhere it costs one sequential
copy of the file.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import h5py

from graspdata.atomic import fsync, temporary_path
from graspdata.errors import GraspDataError

_FICLONE = 0x40049409  # Linux ioctl: share the source's blocks copy-on-write


@contextlib.contextmanager
def rewritten(path: str | Path) -> Iterator[h5py.File]:
    """Yield a writable copy of `path`; it replaces `path` only if the block finishes without an error."""
    path = Path(path)
    tmp = temporary_path(path)
    try:
        _copy(path, tmp)
        with h5py.File(tmp, "r+") as h5:
            yield h5
        fsync(tmp)
        os.replace(tmp, path)
        fsync(path.parent)
    except OSError as exc:
        raise GraspDataError(f"cannot rewrite the file ({exc.strerror or exc})", path) from None
    finally:
        tmp.unlink(missing_ok=True)


def _copy(src: Path, dst: Path) -> None:
    if not _reflink(src, dst):
        shutil.copyfile(src, dst)
    shutil.copymode(src, dst)


def _reflink(src: Path, dst: Path) -> bool:
    """Clone src into dst without copying data, where the file system can (else False)."""
    try:
        import fcntl

        with open(src, "rb") as s, open(dst, "wb") as d:
            fcntl.ioctl(d.fileno(), _FICLONE, s.fileno())
    except (ImportError, OSError):
        return False
    return True
