"""Putting a new export in place so that a complete, loadable export is at the path at every instant.

``gripnet export --out models/site_a`` leaves::

    models/site_a -> site_a.versions/v3    a relative symlink: what --model models/site_a opens
    models/site_a.versions/v3/             the current export (manifest.json + model files)
    models/site_a.versions/v2/             the one before it (a reader may still be loading it;
                                           point the symlink back to return to it)

A new export is written and verified in a temporary folder beside the target, renamed to the
next ``vN`` and only then is the symlink replaced, by one ``rename`` of a new symlink over the
old one: at every instant ``models/site_a`` is the old export or the new one, and a crash or a
kill at any step leaves one of them (and at worst a hidden ``.site_a.*.tmp`` folder). Versions
beyond the newest :data:`KEEP` are removed after the swap.

A target that is a plain export folder (from before this layout) is converted on its next
export: ``renameat2(RENAME_EXCHANGE)`` (Linux 3.15+, glibc 2.28+) swaps the folder and the new
symlink in one step and the old export becomes the version before the new one. Where the
exchange is not available the old folder is moved into the versions folder and the symlink
renamed into place: two renames, with a moment between them when the path holds no export.

The target must be absent, an empty folder, or an earlier export (it has ``manifest.json``):
anything else is refused before any work, so ``--out models`` cannot delete the exports inside
``models``.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import re
import secrets
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

from gripnet.deploy.manifest import MANIFEST_FILE
from gripnet.errors import ExportError

VERSIONS_SUFFIX = ".versions"
KEEP = 2  # the current version and the one before it
_VERSION = re.compile(r"^v([1-9][0-9]*)$")


def versions_dir(out: Path) -> Path:
    """Where the versions of export ``out`` live: ``OUT.versions`` beside it."""
    return out.with_name(out.name + VERSIONS_SUFFIX)


def check_target(out: Path) -> None:
    """Refuse a target that holds anything but an earlier export (nothing there is lost)."""
    if out.is_symlink():
        if not out.exists() or (out / MANIFEST_FILE).is_file():
            return  # a dangling link or an earlier export
        raise ExportError(
            f"{out}: a symlink to {os.readlink(out)}, which is not a gripnet export (no "
            f"{MANIFEST_FILE}); it is not replaced"
        )
    if not out.exists():
        return
    if not out.is_dir():
        raise ExportError(f"{out}: a file, not an export folder; it is not replaced")
    if (out / MANIFEST_FILE).is_file() or not any(out.iterdir()):
        return
    raise ExportError(
        f"{out}: not empty and not an earlier export (no {MANIFEST_FILE}); nothing is written "
        f"there, so nothing in it is lost -- name a folder of its own, e.g. {out / 'site_a'}"
    )


def _plain_export(out: Path) -> bool:
    return not out.is_symlink() and out.is_dir() and (out / MANIFEST_FILE).is_file()


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_tree(folder: Path) -> None:
    """The files and the folder on disk before a rename makes them visible."""
    for p in folder.rglob("*"):
        if p.is_file() and not p.is_symlink():
            _fsync(p)
    _fsync(folder)


def _staging(out: Path) -> Path:
    """A new hidden folder beside ``out`` (``mkdir``: its mode follows the umask)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    while True:
        tmp = out.with_name(f".{out.name}.{secrets.token_hex(4)}.tmp")
        try:
            tmp.mkdir()
            return tmp
        except FileExistsError:
            continue


def _numbers(versions: Path) -> list[int]:
    if not versions.is_dir():
        return []
    return sorted(int(m.group(1)) for p in versions.iterdir() if (m := _VERSION.match(p.name)))


def _commit(tmp: Path, versions: Path, reserve: int) -> Path:
    """Rename the finished folder to the next free ``vN`` (``reserve`` numbers left below it)."""
    versions.mkdir(parents=True, exist_ok=True)
    n = (max(_numbers(versions), default=0)) + 1 + reserve
    while True:
        final = versions / f"v{n}"
        try:
            os.rename(tmp, final)  # a concurrent export that took vN makes this fail
        except OSError as exc:
            if exc.errno in (errno.EEXIST, errno.ENOTEMPTY) or final.exists():
                n += 1
                continue
            raise
        _fsync(versions)
        return final


def exchange(a: Path, b: Path) -> bool:
    """Swap paths ``a`` and ``b`` in one step (``renameat2(RENAME_EXCHANGE)``).

    ``False`` where the system cannot (not Linux, an old glibc or kernel, a file system
    without the flag); other failures raise ``OSError``.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    renameat2.argtypes = [
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_uint,
    ]
    renameat2.restype = ctypes.c_int
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(a), None, str(b))


def _point(out: Path, final: Path, versions: Path) -> None:
    """Make ``out`` the symlink to ``final``; an earlier plain export goes into ``versions``."""
    check_target(out)  # again: the export took a while, and the target may have changed
    link = out.with_name(f".{out.name}.{secrets.token_hex(4)}.link")
    os.symlink(os.path.relpath(final, out.parent), link)
    try:
        if out.is_symlink() or not out.exists():
            os.replace(link, out)  # the one atomic step: old export -> new export
        elif not _plain_export(out):  # an empty folder: no export there to keep
            out.rmdir()
            os.replace(link, out)
        else:
            keep = versions / f"v{int(final.name[1:]) - 1}"
            if exchange(link, out):
                os.rename(link, keep)  # ``link`` is now the old folder's name
            else:
                os.rename(out, keep)
                os.replace(link, out)
    finally:
        if link.is_symlink():
            link.unlink()
    _fsync(out.parent)


def _prune(versions: Path, keep: set[Path]) -> None:
    """Remove versions older than the newest :data:`KEEP`, except those in ``keep``."""
    for n in _numbers(versions)[:-KEEP]:
        old = versions / f"v{n}"
        if Path(os.path.realpath(old)) not in keep:
            shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def publish(out: str | os.PathLike[str], *, versioned: bool = True) -> Iterator[Path]:
    """Yield an empty folder to write an export into; on success it becomes ``out``.

    ``versioned`` (``gripnet export``): the layout in this module's docstring. Otherwise
    (a worker's ``models/vN``, never changed once written) ``out`` must not exist yet and the
    folder is renamed to it. On an exception nothing at ``out`` changes and the temporary
    folder is removed.
    """
    out = Path(out)
    check_target(out)
    if not versioned and out.exists():
        raise ExportError(f"{out}: already exists; a new version needs a new folder")
    versions = versions_dir(out)
    if versioned and versions.exists() and not versions.is_dir():
        raise ExportError(f"{versions}: not a folder (it holds the versions of {out})")
    tmp = _staging(out)
    try:
        yield tmp
        _fsync_tree(tmp)
        if not versioned:
            os.rename(tmp, out)
            _fsync(out.parent)
            return
        final = _commit(tmp, versions, reserve=1 if _plain_export(out) else 0)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    before = Path(os.path.realpath(out))  # the previous export: a reader may be loading it
    _point(out, final, versions)
    _prune(versions, {before, Path(os.path.realpath(out))})
