"""The rules every output file of a command is held to, checked before anything runs.

:func:`CheckOutputs` checks all of a command's outputs at once (each a file of
its own, not an input, in a folder that can be written, none replaced unless
asked), telling files apart by what they are (device and inode, links
followed), not by their names; :class:`LockOutputs` holds them against a
second command while they are written; :func:`NewPartial` and :func:`WriteWhole`
write a file whole or not at all, through a helper file created exclusively
(it never replaces a file of the user's). The MCAP log, the replay page, the
layouts, the plans, the repaired logs and the figures all go through them.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import stat
import tempfile
from pathlib import Path

from sm_drake.errors import SmDrakeError


class LogExistsError(SmDrakeError, FileExistsError):
    """The log file exists and overwriting was not asked for."""


class OutputError(SmDrakeError, ValueError):
    """An output of a command that could not be written: refused before any work starts."""


def CheckName(path: str | Path) -> None:
    """Raises :class:`OutputError` for a name no file can have (a NUL byte in it)."""
    if "\0" in os.fspath(path):
        raise OutputError(f"{os.fspath(path)!r} holds a NUL byte, which no file name can; give another")


def FileKey(path: str | Path) -> tuple:
    """What names one file, whatever the name it is reached by.

    An existing file: its device and inode (symbolic links followed, so a
    link and a hard link are the file they lead to). A file yet to be made:
    the device and inode of its nearest existing folder (links followed),
    then the rest of its path.
    """
    CheckName(path)
    path = Path(os.path.abspath(path))
    try:
        info = path.stat()
        return ("file", info.st_dev, info.st_ino)
    except OSError:
        pass
    rest = [path.name]
    folder = path.parent
    while True:
        try:
            info = folder.stat()
            break
        except OSError:
            if folder == folder.parent:
                return ("path", str(path))
            rest.append(folder.name)
            folder = folder.parent
    return ("new", info.st_dev, info.st_ino, *reversed(rest))


def CheckOutputs(*outputs: str | Path | None, overwrite: bool = False, inputs=()) -> None:
    """Every output of one command, checked before anything runs or is written.

    Each output (``None`` ones skipped) must be a file of its own: not the
    file of another output or of an input (compared by device and inode,
    symbolic and hard links followed), not a directory, not a dangling link,
    not an existing file unless ``overwrite``, and in a folder that exists or
    can be made and that this process may write.

    Raises:
        LogExistsError: an output exists and ``overwrite`` is False.
        OutputError: any other reason, in one line naming the path.
    """
    claimed: dict[tuple, tuple[str, Path]] = {}
    for p in inputs:
        if p is not None:
            claimed.setdefault(FileKey(p), ("the input", Path(p)))
    for output in outputs:
        if output is None:
            continue
        path = Path(output)
        key = FileKey(path)
        if key in claimed:
            role, name = claimed[key]
            by = "" if os.path.abspath(name) == os.path.abspath(path) else ", one file by two names"
            raise OutputError(
                f"{path} is given twice (as {role} {name} and as an output{by}); give each its own file"
            )
        claimed[key] = ("the output", path)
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


def _LockFolder() -> Path:
    """This user's folder of lock files (in the temporary folder, private to the user)."""
    folder = Path(tempfile.gettempdir()) / f"sm-drake-locks-{os.getuid()}"
    with contextlib.suppress(FileExistsError):
        folder.mkdir(mode=0o700)
    info = folder.lstat()
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid():
        raise OutputError(f"{folder} is not a folder of this user's; remove it (sm-drake keeps locks there)")
    return folder


def _LockKeys(path: Path) -> set[tuple]:
    """The keys a writer of ``path`` locks: the file it is (if it exists) and the name it has (links
    in its folders followed), so that a link, a hard link and the name itself all meet."""
    folder = FileKey(path.parent)
    keys = {("name", *folder, path.name)}
    if path.is_symlink() or path.exists():
        target = Path(os.path.realpath(path))
        keys.add(("name", *FileKey(target.parent), target.name))
    if path.exists():
        keys.add(FileKey(path))
    return keys


class LockOutputs:
    """An exclusive lock on each output while a command writes it (a context manager).

    Two commands told to write one file (both with ``--overwrite``), by one
    name or by two (a symbolic or hard link), would interleave into a corrupt
    file; the second is refused instead. Each lock is ``flock`` on a file
    named by a hash of what the output is (its device and inode, and its
    folder's and its name), in a private folder of the user's under the
    temporary folder: never beside the output, so it can neither collide with
    a file of the user's nor make a long name too long. The kernel releases a
    lock if the process dies, so a stale one never blocks. Not told apart: two
    users writing one file at once, and a hard link made to an output only
    after its writer began (the file did not exist when it was locked).

    Raises:
        OutputError: another process holds the lock of an output.
    """

    def __init__(self, *outputs: str | Path | None):
        self._paths = [Path(output) for output in outputs if output is not None]
        self._held: list[tuple[Path, int]] = []

    def __enter__(self):
        folder = _LockFolder() if self._paths else None
        for path in self._paths:
            for key in sorted(_LockKeys(path), key=repr):
                digest = hashlib.sha256(repr(key).encode("utf-8", "surrogateescape")).hexdigest()[:32]
                lock = folder / f"{digest}.lock"
                if any(held == lock for held, _ in self._held):
                    continue
                fd = _TakeLock(lock)
                if fd is None:
                    self.__exit__()
                    raise OutputError(
                        f"{path} is being written by another sm-drake; wait for it, or choose another file"
                    )
                self._held.append((lock, fd))
        return self

    def __exit__(self, *exc) -> bool:
        for lock, fd in reversed(self._held):
            lock.unlink(missing_ok=True)  # while held: a waiting process sees it gone and takes a new one
            os.close(fd)
        self._held = []
        return False


def _TakeLock(lock: Path) -> int | None:
    """The descriptor of ``lock`` held with ``flock``, or None if another process holds it."""
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:  # the holder before removed it on release: lock the file now there instead
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)


def _Umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def NewPartial(out: str | Path) -> Path:
    """A new, empty helper file beside ``out`` to write it into before renaming it to ``out``.

    Created exclusively (``O_EXCL``) under a name of its own, hidden
    (``.<name>.<random>.partial``), so it never replaces a file of the
    user's; its permissions those a new file gets. The folder is made if
    need be.
    """
    out = Path(out)
    CheckName(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    stem = out.name if len(os.fsencode(out.name)) <= 200 else "sm-drake"
    fd, name = tempfile.mkstemp(prefix=f".{stem}.", suffix=".partial", dir=out.parent)
    try:
        os.fchmod(fd, 0o666 & ~_Umask())
    finally:
        os.close(fd)
    return Path(name)


def WriteWhole(path: str | Path, data: str | bytes) -> None:
    """Writes ``data`` to ``path`` whole or not at all: into a :func:`NewPartial`, then renamed.

    The rename replaces ``path`` itself (a symbolic link there is replaced,
    never written through); the helper file is removed if anything fails.
    """
    path = Path(path)
    partial = NewPartial(path)
    try:
        with open(partial, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        partial.replace(path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


def CheckLogPath(path: str | Path, *, overwrite: bool = False) -> None:
    """Raises LogExistsError if ``path`` exists and ``overwrite`` is False; touches nothing."""
    path = Path(path)
    if path.is_dir():
        raise LogExistsError(f"{path} is a directory; expected a file name")
    if path.exists() and not overwrite:
        raise LogExistsError(f"{path} exists; pass --overwrite to replace it, or choose another file")
