"""One writer per run directory: an exclusive lock that ``run``, ``report``, ``validate``
and ``perf`` hold while they write into it.

The lock is ``fcntl.flock`` on ``DIR/.ndqp.lock``, which also names the holder (pid and
command), so that a second writer is refused with a line that says who holds it. The
kernel drops the lock when its holder exits, however it exits (a killed run leaves no
stale lock); the file itself stays (it is empty but for the holder's line) and is not
part of the run's results.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from problems.errors import ConfigError

LOCK = ".ndqp.lock"


@contextmanager
def hold(directory: str | Path, command: str) -> Iterator[None]:
    """Hold the exclusive lock of ``directory`` (created if absent) for ``command``.

    A refused or failed command leaves no trace where no run was written: neither the
    lock file nor a directory this call created.

    Raises
    ------
    ConfigError
        If another process holds the lock (naming its pid and command), or the
        directory cannot be created or locked (naming the reason).
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f"--out {directory}: is a file; give a directory")
    if directory.is_symlink() and not directory.exists():
        raise ConfigError(
            f"--out {directory}: is a symbolic link to a missing folder ({os.readlink(directory)}); "
            "create the folder or choose another directory"
        )
    created = not directory.exists()
    lock_created = not (directory / LOCK).exists()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd = os.open(directory / LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise ConfigError(f"--out {directory}: cannot be used ({exc.strerror or exc})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip() or "unknown"
            raise ConfigError(
                f"{directory}: in use by another ndqp ({holder}); wait for it to finish, "
                "or choose another directory"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}, ndqp {command}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock
        _tidy(directory, created, lock_created)


def _tidy(directory: Path, created: bool, lock_created: bool) -> None:
    """Leave no trace where no run was written: the lock file this call made goes when
    the directory holds no run (meta.json), the directory it made when it is empty."""
    try:
        if lock_created and not (directory / "meta.json").exists():
            (directory / LOCK).unlink(missing_ok=True)
        if created and not any(directory.iterdir()):
            directory.rmdir()
    except OSError:
        pass  # another process wrote there meanwhile: leave it
