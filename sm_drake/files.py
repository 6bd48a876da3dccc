"""The rules every output file of a command is held to, checked before anything runs.

:func:`CheckOutputs` checks all of a command's outputs at once (each a file of
its own, not an input, in a folder that can be written, none replaced unless
asked); :class:`LockOutputs` holds them against a second command while they are
written; :func:`PartialPath` and :func:`WriteWhole` write a file whole or not at
all. The MCAP log, the replay page, the layouts, the plans and the figures all
go through them.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path


class LogExistsError(FileExistsError):
    """The log file exists and overwriting was not asked for."""


class OutputError(ValueError):
    """An output of a command that could not be written: refused before any work starts."""


def CheckOutputs(*outputs: str | Path | None, overwrite: bool = False, inputs=()) -> None:
    """Every output of one command, checked before anything runs or is written.

    Each output (``None`` ones skipped) must be a file of its own: distinct
    from the other outputs and from the ``inputs`` (symbolic links followed),
    not a directory, not a dangling link, not an existing file unless
    ``overwrite``, and in a folder that exists or can be made and that this
    process may write.

    Raises:
        LogExistsError: an output exists and ``overwrite`` is False.
        OutputError: any other reason, in one line naming the path.
    """
    claimed: dict[Path, str] = {Path(p).resolve(): f"the input {p}" for p in inputs if p is not None}
    for output in outputs:
        if output is None:
            continue
        path = Path(output)
        key = path.resolve()
        if key in claimed:
            raise OutputError(
                f"{path} is given twice (as {claimed[key]} and as an output); give each its own file"
            )
        claimed[key] = f"the output {path}"
        if path.is_symlink() and not path.exists():
            raise OutputError(
                f"{path} is a symbolic link to nothing ({os.readlink(path)}); remove it or choose another"
            )
        if path.exists() and not path.is_file() and not path.is_dir():
            raise OutputError(
                f"{path} is not a regular file (a device, a pipe, a socket); expected a file name"
            )
        CheckLogPath(path, overwrite=overwrite)
        folder = path.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise OutputError(f"cannot write {path}: {folder} is not a folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise OutputError(f"cannot write {path}: no permission to write in {folder}")


class LockOutputs:
    """An exclusive lock on each output while a command writes it (a context manager).

    Two commands told to write one file (both with ``--overwrite``) would
    interleave into a corrupt file; the second is refused instead. The lock is
    ``flock`` on a hidden ``.<name>.lock`` beside the file, removed on exit; the
    kernel releases it if the process dies, so a stale one never blocks.

    Raises:
        OutputError: another process holds the lock of an output.
    """

    def __init__(self, *outputs: str | Path | None):
        self._paths = [Path(output) for output in outputs if output is not None]
        self._held: list[tuple[Path, int]] = []

    def __enter__(self):
        for path in self._paths:
            lock = path.with_name(f".{path.name}.lock")
            lock.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                self.__exit__()
                raise OutputError(
                    f"{path} is being written by another sm-drake; wait for it, or choose another file"
                ) from None
            self._held.append((lock, fd))
        return self

    def __exit__(self, *exc) -> bool:
        for lock, fd in reversed(self._held):
            lock.unlink(missing_ok=True)
            os.close(fd)
        self._held = []
        return False


def PartialPath(out: str | Path) -> Path:
    """Where an output is written before it is whole: ``out`` + ``.partial``, renamed to ``out`` then."""
    out = Path(out)
    return out.with_name(out.name + ".partial")


def WriteWhole(path: str | Path, text: str) -> None:
    """Writes ``text`` to ``path`` whole or not at all: through :func:`PartialPath`, then renamed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = PartialPath(path)
    partial.write_text(text)
    partial.replace(path)


def CheckLogPath(path: str | Path, *, overwrite: bool = False) -> None:
    """Raises LogExistsError if ``path`` exists and ``overwrite`` is False; touches nothing."""
    path = Path(path)
    if path.is_dir():
        raise LogExistsError(f"{path} is a directory; expected a file name")
    if path.exists() and not overwrite:
        raise LogExistsError(f"{path} exists; pass --overwrite to replace it, or choose another file")
