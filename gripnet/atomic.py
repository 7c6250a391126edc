"""Atomic, durable writes (a reader sees the old file or the new one, never half of either),
the exclusive lock that serialises changes to a dataset, and the one checked reader of JSON
object files.

Everything gripnet writes goes through a temporary file or folder in the target's folder
(unique, so parallel sweep jobs never share one) and one ``os.replace``. Temporary files and
folders are created with the modes ``open``/``mkdir`` would give (0666 and 0777 less the
umask), so a group-shared dataset stays shared. Before the rename the new data is fsynced and
after it the parent folder, so that after a power cut the target holds the old or the new
content, not an empty file. On error the temporary file or folder is removed and the target is
untouched.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import logging
import math
import os
import re
import secrets
import shutil
import signal
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

# Names of the temporary files and folders written here (and by earlier versions, which used
# tempfile's 8-character names): ``.NAME.XXXXXXXX.tmp[.SUFFIX]`` and ``.NAME.XXXXXXXX.old``.
# ``gripnet dataset validate --repair`` removes leftovers of interrupted writes by this name.
_TEMP_NAME = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.(tmp(\.[A-Za-z0-9]+)?|old)$")


def is_temp_name(name: str) -> bool:
    """Whether ``name`` is one of the temporary names that atomic writes use."""
    return bool(_TEMP_NAME.match(name))


def _temp_path(parent: Path, stem: str, suffix: str, *, folder: bool) -> Path:
    """Create and return a new, unique temporary file or folder in ``parent``.

    Not ``tempfile.mkstemp``/``mkdtemp``: those make 0600 files and 0700 folders whatever the
    umask. ``O_EXCL`` and ``mkdir`` fail on an existing name, so two processes never share one.
    """
    for _ in range(100):
        tmp = parent / f".{stem}.{secrets.token_hex(4)}{suffix}"
        try:
            if folder:
                os.mkdir(tmp, 0o777)
            else:
                os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(parent))


def _fsync(path: str | os.PathLike[str]) -> None:
    """Flush ``path`` (a file or a folder's entries) to stable storage."""
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    except OSError as exc:
        # Some file systems cannot fsync a folder; there is nothing better to do there.
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise
    finally:
        os.close(fd)


def fsync_dir(folder: str | os.PathLike[str]) -> None:
    """Make renames and new entries in ``folder`` durable."""
    _fsync(folder)


def fsync_tree(folder: str | os.PathLike[str]) -> None:
    """fsync every file and folder under ``folder`` (before it is renamed into place)."""
    for dirpath, _dirnames, filenames in os.walk(folder):
        for name in filenames:
            path = os.path.join(dirpath, name)
            if not os.path.islink(path):
                _fsync(path)
        _fsync(dirpath)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); rename it into place on success.

    The caller writes the temporary file (any writer that opens the path); it is then fsynced,
    renamed over ``path`` and the folder fsynced.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_path(path.parent, path.stem, f".tmp{path.suffix}", folder=False)
    try:
        yield tmp
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def json_safe(obj: Any) -> Any:
    """NaN becomes null: JSON has no NaN, and a missing number must not read as zero.

    NumPy scalars become Python numbers, tuples lists and keys strings.
    """
    if isinstance(obj, float):
        return None if math.isnan(obj) or math.isinf(obj) else obj
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    return obj


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json_atomic(
    path: str | os.PathLike[str], data: Any, *, indent: int = 2, sort_keys: bool = False
) -> Path:
    return write_text_atomic(path, json.dumps(data, indent=indent, sort_keys=sort_keys) + "\n")


def savefig_atomic(fig: Any, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """``fig.savefig`` through a temporary file (format from ``path``'s suffix)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".").lower() or "png")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return path


@contextlib.contextmanager
def staged_dir(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a new temporary folder beside ``folder``; remove it on exit unless it was moved.

    The caller fills it and commits it (:func:`commit_dir`, or its own rename under a lock).
    While the block runs the temporary folder is flock-ed, so that a repair in another process
    (:func:`in_use`) never deletes a folder that is still being written.
    """
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_path(folder.parent, folder.name, ".tmp", folder=True)
    fd = os.open(tmp, os.O_RDONLY | os.O_CLOEXEC)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield tmp
    finally:
        # Removed under the flock: a repair that finds it free finds it gone or committed.
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        os.close(fd)


def in_use(folder: str | os.PathLike[str]) -> bool:
    """Whether a :func:`staged_dir` of a live process is writing ``folder``."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # also releases a lock taken here
    return False


def commit_dir(tmp: str | os.PathLike[str], folder: str | os.PathLike[str]) -> None:
    """fsync the filled folder ``tmp``, move it to ``folder`` (replacing one) and fsync the parent."""
    with swapped_in(tmp, folder):
        pass


@contextlib.contextmanager
def swapped_in(tmp: str | os.PathLike[str], folder: str | os.PathLike[str]) -> Iterator[None]:
    """Move the filled folder ``tmp`` to ``folder`` for the block; undo the move if it fails.

    For a folder that must appear together with another change (a recording and its manifest
    row): the block makes that change, and if it raises, ``folder`` is back as it was (an
    earlier version restored, a new one removed). The folder is fsynced before it appears and
    its parent after, so that after a crash the change the block made never refers to a folder
    that is not on disk.
    """
    tmp, folder = Path(tmp), Path(folder)
    fsync_tree(tmp)
    old = move_aside(folder)
    try:
        os.replace(tmp, folder)
    except BaseException:
        if old is not None:
            os.replace(old, folder)
        raise
    try:
        fsync_dir(folder.parent)
        yield
    except BaseException:
        new = move_aside(folder)
        if old is not None:
            os.replace(old, folder)
        if new is not None:
            shutil.rmtree(new, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_dir(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary folder beside ``folder``; on success it replaces ``folder`` whole.

    On error the temporary folder is removed and ``folder`` (an earlier version) is left as it
    was, so a reader never finds half of a new folder.
    """
    with staged_dir(folder) as tmp:
        yield tmp
        commit_dir(tmp, folder)


def move_aside(folder: Path) -> Path | None:
    """Rename an existing ``folder`` to a temporary name beside it and return that (or None)."""
    if not folder.exists() and not folder.is_symlink():
        return None
    for _ in range(100):
        old = folder.with_name(f".{folder.name}.{secrets.token_hex(4)}.old")
        if not old.exists():
            os.replace(folder, old)
            return old
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(folder.parent))


def replace_dir(tmp: Path, folder: Path) -> None:
    """Move folder ``tmp`` to ``folder``, replacing an existing one (:func:`commit_dir`)."""
    commit_dir(tmp, folder)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold back Ctrl-C (SIGINT) and SIGTERM while the block runs; deliver them after it.

    For the few renames that must happen together (a recording folder and its manifest row).
    Signal handlers can only be set in the main thread; elsewhere this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        received.append(signum)

    previous = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        for signum in dict.fromkeys(received):
            signal.raise_signal(signum)


class _HeldLock:
    """One process's hold on one lock file: flock once, re-entered by the holding thread."""

    def __init__(self) -> None:
        self.pid = os.getpid()
        self.thread_lock = threading.RLock()
        self.fd: int | None = None
        self.depth = 0


_HELD: dict[str, _HeldLock] = {}
_HELD_GUARD = threading.Lock()


@contextlib.contextmanager
def exclusive_lock(path: str | os.PathLike[str], what: str = "") -> Iterator[None]:
    """Hold an exclusive ``flock`` on the file ``path`` (created if missing) for the block.

    Other processes wait at the same call; other threads of this process too. The holding
    thread may enter again (a dataset change that calls another one). The lock file is never
    deleted: a process waiting on a deleted file would hold a lock nobody else sees.
    """
    key = os.path.realpath(path)
    with _HELD_GUARD:
        held = _HELD.get(key)
        if held is None or held.pid != os.getpid():  # a forked child holds nothing
            held = _HELD[key] = _HeldLock()
    with held.thread_lock:
        if held.depth == 0:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
            try:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    log.info("waiting for %s (another process is changing it)", what or path)
                    fcntl.flock(fd, fcntl.LOCK_EX)
            except BaseException:
                os.close(fd)
                raise
            held.fd = fd
        held.depth += 1
        try:
            yield
        finally:
            held.depth -= 1
            if held.depth == 0 and held.fd is not None:
                os.close(held.fd)  # closing the descriptor releases the flock
                held.fd = None


def read_json(path: str | os.PathLike[str], error: type[Exception]) -> Any:
    """The JSON value in ``path``; unreadable or invalid JSON raises ``error`` naming the file
    and line."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise error(f"{path}: invalid JSON at line {exc.lineno}: {exc.msg}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a text file (corrupt?)") from None
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from None


def read_json_object(path: str | os.PathLike[str], error: type[Exception]) -> dict[str, Any]:
    """The JSON object in ``path``; anything else raises ``error`` naming the file and line.

    Callers check that the file exists first, with a hint of their own about what it is.
    """
    data = read_json(path, error)
    if not isinstance(data, dict):
        raise error(f"{path}: must hold a JSON object")
    return data
