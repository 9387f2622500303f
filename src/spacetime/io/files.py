"""Writing files so that nothing is ever left half-written: a temp file in the same folder, then a rename;
a set of files: a temp folder next to the target, then a swap."""

from __future__ import annotations

import errno
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Callable


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` atomically (readers see the old file or the new one, never a part)."""
    return write_atomic_with(path, lambda f: f.write(data.encode() if isinstance(data, str) else data))


def write_atomic_with(path: str | Path, writer: Callable) -> Path:
    """Call ``writer(binary_file)`` on a temp file next to ``path``, then rename it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp makes the file owner-only; results are ordinary files, so honour the umask instead.
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as f:
            writer(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def cannot_swap(out: str | Path) -> str | None:
    """Why the folder ``out`` cannot be replaced by ``swap_in`` (None: it can): the working folder or one
    above it (the swap would take it from under the process and its shell), or a mount point (no rename)."""
    out = real_folder(out)
    if not out.is_dir():
        return None
    here, there = Path.cwd().resolve(), out.resolve()
    if here == there or there in here.parents:
        return f"{out} is the working folder or holds it; give a folder of its own, e.g. {out / 'out'}"
    if os.path.ismount(there):
        return f"{out} is a mount point; give a folder inside it"
    return None


def staging_folder(out: str | Path) -> Path:
    """A new empty hidden folder next to ``out`` (``.NAME.new-XXXX``, on the same file system) in which to
    build a set of files that ``swap_in`` then puts in place as one unit. Creates ``out``'s parents.
    Raises ``OSError`` when nothing can be written there (``out`` an existing file, a read-only place),
    ``ValueError`` when ``out`` cannot be swapped (``cannot_swap``)."""
    out = real_folder(out)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} is a file, not a folder")
    why = cannot_swap(out)
    if why is not None:
        raise ValueError(why)
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=out.parent))
    umask = os.umask(0)  # mkdtemp makes the folder owner-only; it becomes an ordinary folder: the umask's
    os.umask(umask)
    os.chmod(stage, 0o777 & ~umask)
    return stage


def real_folder(out: str | Path) -> Path:
    """``out`` as an absolute path, or the folder it links to: a symlinked output folder is written
    through, not replaced."""
    out = Path(out)
    return Path(os.path.realpath(out)) if out.is_symlink() else Path(os.path.abspath(out))


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)  # no data copied, and the file stays in the old folder too
    except OSError:
        shutil.copy2(src, dst)


def _carry_over(old: Path, new: Path) -> list[str]:
    """Give ``new`` every entry of ``old`` that ``new`` does not have (hard links where possible)."""
    carried = []
    for entry in sorted(old.iterdir()):
        target = new / entry.name
        if target.exists() or target.is_symlink():
            continue
        if entry.is_symlink():
            os.symlink(os.readlink(entry), target)
        elif entry.is_dir():
            shutil.copytree(entry, target, symlinks=True, copy_function=_link_or_copy)
        else:
            _link_or_copy(str(entry), str(target))
        carried.append(entry.name)
    return carried


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``); False where that is not available."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    if renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    if ctypes.get_errno() in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False  # an old kernel or a file system without it
    raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()), str(a))


def swap_in(staging: str | Path, out: str | Path, previous: str | Path | None = None) -> Path | None:
    """Put the folder ``staging`` (from ``staging_folder``) in place as ``out``, as one unit.

    Entries of an existing ``out`` that ``staging`` does not have (files a user put there) are carried over
    into the new folder unchanged (hard-linked). Then the two folders are exchanged in one rename where
    the system has one (Linux), so that a reader of ``out`` sees the old set of files or the new set, never
    a mix; elsewhere the old folder is renamed aside first, so that ``out`` is briefly absent, never mixed.
    A symlinked ``out`` is followed (the folder it points to is the one replaced).
    The old folder is then deleted, or, when ``previous`` is given, moved to that path (replacing what
    was there), which is returned. Returns None when nothing was kept aside.
    """
    staging, out = Path(staging), real_folder(out)
    if not out.exists():
        os.rename(staging, out)
        return None
    _carry_over(out, staging)
    holder = None  # the folder that holds the renamed-aside old set, without an exchange
    if _exchange(staging, out):
        old = staging  # the exchange left the old set here
    else:
        holder = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        old = holder / out.name
        os.rename(out, old)
        os.rename(staging, out)
    kept = None
    if previous is not None:
        kept = Path(previous)
        if kept.exists():
            shutil.rmtree(kept)
        os.rename(old, kept)
    else:
        shutil.rmtree(old, ignore_errors=True)
    if holder is not None:
        shutil.rmtree(holder, ignore_errors=True)
    return kept
