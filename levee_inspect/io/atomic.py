"""Atomic file and directory publishing: a reader sees the old content or the new, never half.

Public API:
    atomic_writer(path, mode="wb")      context manager yielding an open file; published on clean exit
    atomic_write_bytes(path, data)      -> Path
    atomic_write_text(path, text, encoding="utf-8") -> Path
    atomic_dir(path)                    context manager yielding a temp dir beside `path`; published on exit

How: write into a temporary name in the SAME directory (so the final rename never crosses a
file system), flush + fsync the data, os.replace() onto the target, then fsync the directory so
the rename itself survives a power cut. If the body raises, the temp is removed and the old
target is untouched. Directories cannot be os.replace()d over a non-empty directory, so
atomic_dir swaps them with renameat2(RENAME_EXCHANGE) where the kernel offers it (Linux >= 3.15)
and otherwise falls back to two renames (a reader may then briefly see no directory, never a
partial one).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _fsync_dir(dir_path: Path) -> None:
    # Without this the rename may be lost on a crash even though the data blocks were synced.
    try:
        fd = os.open(dir_path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _target_mode(path: Path) -> int:
    # mkstemp creates 0600; keep the mode of the file we replace, else the usual 0644 (minus umask bits
    # that the old file would also have lost; reading the umask is not thread-safe, so we do not).
    try:
        return path.stat().st_mode & 0o7777
    except FileNotFoundError:
        return 0o644


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike, mode: str = "wb", encoding: str | None = None) -> Iterator[IO]:
    """Open a temp file beside `path` for writing; on clean exit fsync it and os.replace it onto `path`.

    mode: "wb" or "w" (text; encoding defaults to utf-8, newline handling left to the caller via
    newline="" semantics: text is written as given). The parent directory must exist.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"atomic_writer mode must be 'wb' or 'w', got {mode!r}")
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent)
    tmp = Path(tmp_name)
    try:
        if mode == "wb":
            f = os.fdopen(fd, "wb")
        else:
            f = os.fdopen(fd, "w", encoding=encoding or "utf-8", newline="")
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _target_mode(target))
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_dir(parent)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` atomically. Returns the Path."""
    with atomic_writer(path, "wb") as f:
        f.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write `text` to `path` atomically (no newline translation). Returns the Path."""
    return atomic_write_bytes(path, text.encode(encoding))


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two existing paths with renameat2(RENAME_EXCHANGE). False if unsupported."""
    libc_name = ctypes.util.find_library("c")
    if libc_name is None:
        return False
    try:
        libc = ctypes.CDLL(libc_name, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    # ENOSYS / EINVAL (file system without exchange support): use the fallback; anything else is real.
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _fsync_tree(root: Path) -> None:
    for dirpath, _dirnames, filenames in os.walk(root):
        for name in filenames:
            p = Path(dirpath) / name
            if p.is_symlink():
                continue
            with open(p, "rb") as f:
                os.fsync(f.fileno())
        _fsync_dir(Path(dirpath))


def _publish_dir(tmp: Path, target: Path, parent: Path) -> None:
    """Put the filled `tmp` at `target`; retried because another process may publish the same target."""
    last: OSError | None = None
    for _attempt in range(8):
        try:
            if target.is_dir() and not target.is_symlink():
                if _exchange(tmp, target):
                    # tmp now holds the old content.
                    _fsync_dir(parent)
                    shutil.rmtree(tmp, ignore_errors=True)
                    return
                old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=parent))
                os.rmdir(old)
                try:
                    os.replace(target, old)
                    os.replace(tmp, target)
                    _fsync_dir(parent)
                finally:
                    shutil.rmtree(old, ignore_errors=True)
                return
            os.replace(tmp, target)
            _fsync_dir(parent)
            return
        except OSError as exc:
            # ENOENT: the target vanished under a concurrent fallback swap; ENOTEMPTY/EEXIST: a concurrent
            # writer published first. Either way, look again and swap with whatever is there now.
            if exc.errno not in (errno.ENOENT, errno.ENOTEMPTY, errno.EEXIST):
                raise
            last = exc
    assert last is not None
    raise last


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield an empty temp directory beside `path`; on clean exit it replaces `path` as a whole.

    Fill the yielded directory; if the body raises, it is deleted and `path` (if any) is untouched.
    An existing `path` directory is swapped out atomically (renameat2) and then removed.
    """
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
    try:
        yield tmp
        _fsync_tree(tmp)
        os.chmod(tmp, 0o755)
        _publish_dir(tmp, target, parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
