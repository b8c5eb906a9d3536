"""What a run wrote into its directory (a manifest), so that ``--overwrite`` removes those
files and nothing else.

Every command that writes into a run directory (``run``, ``report``, ``validate``,
``perf``) runs inside :func:`tracking`: the regular files that are new or changed when it
ends (shards, tables, meta.json, report pages, figures, perf tables) are added to
``DIR/.ndqp-files``. :func:`remove_written` deletes the listed files, plus the shards
that carry an ndqp matrix hash (a run killed before it could list them); a user's own
file beside them is never listed, so never removed. Nothing is followed out of the
directory: a symbolic link among the run's folders is refused (:func:`refuse_links`).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from problems.errors import ConfigError

MANIFEST = ".ndqp-files"
#: The folders a run writes into; none may be a symbolic link.
RUN_FOLDERS = ("shards", "figures", "perf")
#: Files of the directory's own bookkeeping, never results.
_OWN = {MANIFEST, ".ndqp.lock"}


_SHARD = re.compile(r"^.+-[0-9a-f]{10}\.(steps|summary)\.parquet$")


def is_shard(path: Path, hash_key: bytes) -> bool:
    """A shard of an ndqp run: named as :func:`bench.store.shard_name` names them and
    tagged with a matrix hash (``hash_key`` in its Parquet metadata), or unreadable under
    such a name."""
    if not path.is_file() or not _SHARD.match(path.name):
        return False
    try:
        return hash_key in (pq.read_schema(path).metadata or {})
    except (pa.ArrowInvalid, OSError):
        return True


def refuse_links(directory: Path) -> None:
    """Raise if one of the run's folders is a symbolic link (writing or deleting through
    it would reach files outside the run directory)."""
    for name in RUN_FOLDERS:
        if (directory / name).is_symlink():
            raise ConfigError(
                f"{directory / name}: is a symbolic link; a run directory's {name}/ must be "
                "a real folder inside it (remove the link, or choose another directory)"
            )


def _snapshot(directory: Path) -> dict[str, tuple[int, int, int]]:
    """(inode, size, mtime) of every regular file under ``directory``, symbolic links
    neither followed nor listed."""
    out = {}
    if not directory.is_dir():
        return out
    for root, folders, files in os.walk(directory):  # os.walk does not follow links
        for name in files:
            path = os.path.join(root, name)
            try:
                info = os.lstat(path)
            except OSError:
                continue
            if os.path.isfile(path) and not os.path.islink(path):
                key = os.path.relpath(path, directory)
                out[key] = (info.st_ino, info.st_size, info.st_mtime_ns)
        folders[:] = [f for f in folders if not os.path.islink(os.path.join(root, f))]
    return out


def recorded(directory: Path) -> list[str]:
    """The manifest's relative paths (none for a run that has no manifest)."""
    try:
        text = (directory / MANIFEST).read_text(encoding="utf-8")
    except (FileNotFoundError, NotADirectoryError):
        return []
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{directory / MANIFEST}: unreadable ({exc})") from None
    return sorted({line for line in text.splitlines() if line})


def _record(directory: Path, paths: list[str]) -> None:
    new = sorted(set(paths) - set(recorded(directory)) - _OWN)
    if new and directory.is_dir():
        with open(directory / MANIFEST, "a", encoding="utf-8") as handle:
            handle.write("".join(f"{p}\n" for p in new))


@contextmanager
def tracking(directory: str | Path) -> Iterator[None]:
    """Add the files written during the block to the manifest, however the block ends
    (an interrupted run lists the shards it wrote)."""
    directory = Path(directory)
    before = _snapshot(directory)
    try:
        yield
    finally:
        after = _snapshot(directory)
        _record(directory, [p for p, key in after.items() if before.get(p) != key])


def remove_written(directory: Path, shard_is_ours) -> list[str]:
    """Remove the files a run wrote here: those listed, and the shards for which
    ``shard_is_ours(path)`` is true. Returns the removed relative paths. Folders left
    empty are removed; nothing outside ``directory`` is touched."""
    refuse_links(directory)
    root = directory.resolve()
    removed = []
    candidates = set(recorded(directory))
    shards = directory / "shards"
    if shards.is_dir():
        candidates |= {os.path.relpath(p, directory) for p in shards.iterdir() if shard_is_ours(p)}
    for relative in sorted(candidates):
        path = directory / relative
        # inside the directory through real folders only
        parents = [directory / p for p in Path(relative).parents if str(p) != "."]
        if not path.parent.resolve().is_relative_to(root) or any(p.is_symlink() for p in parents):
            continue
        if path.is_file() or path.is_symlink():
            path.unlink()
            removed.append(relative)
    for name in RUN_FOLDERS:
        folder = directory / name
        if folder.is_dir() and not folder.is_symlink() and not any(folder.iterdir()):
            folder.rmdir()
    (directory / MANIFEST).unlink(missing_ok=True)
    return removed
