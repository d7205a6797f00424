"""
Output paths created atomically, and bag names that stay inside their folder.

A file or folder is written under a temporary name beside its destination and renamed into
place only when it is complete, so a run that fails midway (full disk, read-only folder,
SIGKILL) leaves no partial output that blocks a retry: at worst a hidden ``.*.tmp-<pid>``
entry, which the next attempt does not look at. Every failure is a ``BagError`` with the
path and the reason in one line.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from bistable_sim.bag.errors import BagError


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def describe_os_error(err: OSError) -> str:
    """Return an ``OSError`` as a short phrase: the reason, without a repeated path."""
    return err.strerror or type(err).__name__


def check_name(name: str, *, what: str = "bag_name") -> str:
    """
    Return ``name`` if it is a single path component, else raise ``BagError``.

    A single component has no ``/`` (nor the platform's separator), is not ``.`` or ``..``,
    is not empty and has no NUL character, so ``folder / name`` stays inside ``folder``.
    """
    bad = (not name or name in (".", "..") or "/" in name or os.sep in name
           or (os.altsep is not None and os.altsep in name) or "\0" in name)
    if bad:
        raise BagError(f"{what} must be a single path component (no '/', not '.' or '..', not empty), "
                       f"got {name!r}")
    return name


def _check_parent(path: Path, *, create: bool = False) -> None:
    parent = path.parent
    if create:
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise BagError(f"cannot create {path}: {describe_os_error(err)}") from err
    if not parent.is_dir():
        raise BagError(f"cannot create {path}: the folder {parent} does not exist")


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike[str]) -> Iterator[BinaryIO]:
    """
    Open a binary file to write ``path`` atomically: it appears there, complete, only on success.

    The data go to a temporary file beside ``path``; when the ``with`` block ends without an
    exception it is flushed, synced and renamed over ``path`` (replacing an older file). On an
    exception the temporary file is removed and ``path`` is untouched. An ``OSError`` is raised
    as ``BagError``.
    """
    path = Path(os.path.abspath(path))
    _check_parent(path)
    tmp = _temporary(path)
    try:
        stream = tmp.open("wb")
    except OSError as err:
        raise BagError(f"cannot write {path}: {describe_os_error(err)}") from err
    try:
        with stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        tmp.replace(path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise BagError(f"cannot write {path}: {describe_os_error(err)}") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see ``atomic_file``)."""
    with atomic_file(path) as stream:
        stream.write(data)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see ``atomic_file``)."""
    write_bytes_atomic(path, text.encode("utf-8"))


def save_figure_atomic(fig: object, path: str | os.PathLike[str], *, fmt: str | None = None, **kwargs: object) -> None:
    """Save a matplotlib figure to ``path`` atomically; the format is ``fmt`` or ``path``'s suffix."""
    path = Path(path)
    fmt = fmt or path.suffix.lstrip(".") or "png"
    with atomic_file(path) as stream:
        fig.savefig(stream, format=fmt, **kwargs)  # type: ignore[attr-defined]


def make_output_dir(path: str | os.PathLike[str]) -> Path:
    """Create the folder ``path`` (and its parents) if needed; ``BagError`` in one line if it cannot be."""
    path = Path(path)
    if str(path) == "":
        raise BagError("the output folder must not be empty")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise BagError(f"cannot create the folder {path}: {describe_os_error(err)}") from err
    return path


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """
    Build a new folder ``path`` atomically: yield a temporary folder, rename it to ``path`` on success.

    ``path`` must not exist, or be an empty folder (which is then replaced); missing parent
    folders are created. On an exception
    the temporary folder and everything in it are removed, so a retry finds ``path`` as before.
    ``OSError`` becomes ``BagError``.
    """
    path = Path(os.path.abspath(path))
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise BagError(f"destination {path} already exists and is not an empty folder")
    _check_parent(path, create=True)
    tmp = _temporary(path)
    try:
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
    except OSError as err:
        raise BagError(f"cannot create {path}: {describe_os_error(err)}") from err
    try:
        yield tmp
        if path.is_dir():
            path.rmdir()
        tmp.rename(path)
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise BagError(f"cannot write {path}: {describe_os_error(err)}") from err
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
