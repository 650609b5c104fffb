"""Output folders that are never partial and never shared by two runs.

* :func:`out_dir` checks ``--out`` (a folder, or creatable, and writable);
  :func:`out_file` a ``--out`` that names a file.
* :class:`Lock` holds ``<out>/.<name>.lock`` for one process: an exclusive
  ``flock`` on a file holding the holder's pid. A second process is refused
  with that pid. The kernel drops the lock when its process dies, so a lock
  file left by a killed run is stale and simply taken over.
* :func:`atomic_dir` writes ``<out>/<name>/`` into a hidden temporary folder
  beside it and renames it into place when complete; on any error or
  interrupt the temporary folder is removed and an earlier ``<out>/<name>/``
  stays as it was.
* :func:`atomic_write` does the same for one file (``os.replace``).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
from pathlib import Path
from typing import Iterator

from fluidamp.errors import OutputBusyError, OutputError


def out_file(out: str | Path, what: str, option: str = "--out") -> Path:
    """``out`` as a file to write (``what`` names it), or an :class:`OutputError` if it is a folder."""
    out = Path(out)
    if out.is_dir():
        raise OutputError(f"{option} {out}: is a folder, expected the {what} to write")
    return out


def out_dir(out: str | Path, option: str = "--out") -> Path:
    """``out`` as a folder that exists and can be written, or an :class:`OutputError`."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{option} {out}: is a file, expected a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{option} {out}: cannot create the folder ({e.strerror or e})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {out}: folder is not writable")
    return out


class Lock:
    """Exclusive hold of ``path`` (a lock file) by this process; re-entrant
    within the process (``fluidamp run`` holds it over the simulation and
    :meth:`fluidamp.Result.save` takes it again)."""

    _held: dict[str, int] = {}

    def __init__(self, path: Path, what: str):
        self.path, self.what, self.fd = Path(path), what, None

    def __enter__(self) -> "Lock":
        key = os.path.abspath(self.path)
        if key in Lock._held:
            Lock._held[key] += 1
            return self
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as e:
                raise OutputError(f"{self.what}: cannot create the lock file {self.path} ({e.strerror or e})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise OutputBusyError(
                    f"{self.what} is being written by another fluidamp process (pid {pid}, lock {self.path}); "
                    "wait for it to finish or choose another --out"
                ) from None
            # the holder before us may have unlinked the file after we opened
            # it: hold the lock only on the file the path names now
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self.fd = fd
        Lock._held[key] = 1
        return self

    def __exit__(self, *exc) -> bool:
        key = os.path.abspath(self.path)
        Lock._held[key] -= 1
        if Lock._held[key] == 0:
            del Lock._held[key]
        if self.fd is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)
            os.close(self.fd)
            self.fd = None
        return False


def lock_for(out: Path, name: str) -> Lock:
    """The lock of ``<out>/<name>`` (``<out>/.<name>.lock``)."""
    return Lock(Path(out) / f".{name}.lock", f"--out {Path(out) / name}")


def _tmp_prefix(name: str) -> str:
    # scenario names cannot start with "." (scenario.rs), so these never collide
    return f".{name}.tmp-"


@contextlib.contextmanager
def atomic_dir(out: Path, name: str) -> Iterator[Path]:
    """Yields a temporary folder; on success it becomes ``<out>/<name>``.

    The caller holds :func:`lock_for` ``(out, name)``, so temporary folders
    left by a killed writer of the same name are removed here.
    """
    out = Path(out)
    final = out / name
    if final.resolve().parent != out.resolve():
        raise OutputError(f"name {name!r}: would write outside --out {out}")
    for old in out.glob(_tmp_prefix(name) + "*"):
        shutil.rmtree(old, ignore_errors=True)
    tmp = out / f"{_tmp_prefix(name)}{os.getpid()}"
    tmp.mkdir()
    try:
        yield tmp
        if final.exists() or final.is_symlink():
            # rename(2) does not replace a non-empty folder: move the old one
            # aside first; <out>/<name> is then missing for an instant, never partial
            aside = out / f"{_tmp_prefix(name)}{os.getpid()}-old"
            if final.is_dir() and not final.is_symlink():
                os.rename(final, aside)
                os.rename(tmp, final)
                shutil.rmtree(aside, ignore_errors=True)
            else:
                os.unlink(final)
                os.rename(tmp, final)
        else:
            os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def atomic_write(path: Path, data: str | bytes) -> None:
    """Writes ``path`` through a temporary file beside it and ``os.replace``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        if isinstance(data, str):
            tmp.write_text(data)
        else:
            tmp.write_bytes(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
