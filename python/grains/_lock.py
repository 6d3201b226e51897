"""An exclusive lock on a file beside the data it guards, for processes that share a folder."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def file_lock(lock_path: Path | None) -> Iterator[None]:
    """Holds an exclusive ``flock`` on ``lock_path`` (made if missing; none for None) for the
    block. Where there is no locking (not POSIX, an unwritable folder, a file system without
    locks) the block runs unlocked: callers must stay correct without it, only less tidy."""
    if lock_path is None:
        yield
        return
    try:
        import fcntl

        lock_path.parent.mkdir(parents=True, exist_ok=True)
        f = open(lock_path, "a")  # noqa: SIM115 (held for the block)
    except (ImportError, OSError):
        yield
        return
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX)
        except OSError:
            yield
            return
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
