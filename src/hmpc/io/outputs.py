"""Writing a run's directory: scenario.json, summary.json, Parquet tables, plots.

The layout is the public contract of the README's Outputs section; extra columns are
allowed, renames are not.

A command that writes a directory builds it in a temporary folder beside it
(:func:`staged_dir`) and renames that into place at the end, so the directory is either
the complete new one or untouched, never half-written.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hmpc.control.status import STATUSES
from hmpc.io.columns import COLUMNS, annotate

if TYPE_CHECKING:
    import pyarrow as pa

    from hmpc.io.columns import AnyOrigin
    from hmpc.io.recorder import Columns

#: Columns that hold an emitter id or -1 for "none"; written as nullable integers.
_NULLABLE = {"assigned_emitter"}
#: Columns of integer codes written as dictionary-encoded strings: the code's name.
_CATEGORIES = {"status": STATUSES}


class OutputDirError(ValueError):
    """An output directory that cannot be used (not empty, a file, cannot be created).

    The CLI answers exit code 2; the message names the option.
    """


def table(cols: Columns, name: str | None = None,
          origin: AnyOrigin | None = None) -> pa.Table:
    """A pyarrow Table of column arrays; id columns with -1 become nullable integers.

    With the table's ``name`` (``uavs``, ``emitters``, ``tracks``, ``detections``) each
    column carries its unit and description (:func:`hmpc.io.columns.annotate`), and with an
    ``origin`` (a geodetic run's) the table gains its latitude, longitude and course
    columns.
    """
    import pyarrow as pa

    arrays = {}
    for col, values in cols.items():
        if col in _NULLABLE:
            v = np.asarray(values).astype(np.int64)
            arrays[col] = _arrow(pa, v, valid=v >= 0)
        elif col in _CATEGORIES:
            arrays[col] = _dictionary(pa, values, _CATEGORIES[col])
        else:
            arrays[col] = _arrow(pa, values)
    tab = pa.table(arrays)
    return tab if name is None else annotate(name, tab, origin)


#: numpy dtypes written straight from their buffer (:func:`_arrow`).
_PRIMITIVE = {"f8": "float64", "f4": "float32", "i8": "int64", "i4": "int32", "i2": "int16",
              "i1": "int8", "u8": "uint64", "u4": "uint32", "u2": "uint16", "u1": "uint8"}


def _dictionary(pa: Any, codes: Any, names: tuple[str, ...]) -> Any:
    """A dictionary-encoded string column (int8 indices into ``names``) from integer codes,
    built from buffers as :func:`_arrow` (``pa.array`` of a list would import pandas).
    """
    idx = np.ascontiguousarray(np.asarray(codes, dtype=np.int8))
    data = "".join(names).encode()
    offsets = np.cumsum([0] + [len(n.encode()) for n in names], dtype=np.int32)
    dictionary = pa.Array.from_buffers(pa.string(), len(names),
                                       [None, pa.py_buffer(offsets), pa.py_buffer(data)])
    indices = pa.Array.from_buffers(pa.int8(), len(idx), [None, pa.py_buffer(idx)])
    return pa.DictionaryArray.from_arrays(indices, dictionary)


def _arrow(pa: Any, values: Any, valid: np.ndarray | None = None) -> Any:
    """``pa.array(values)`` (with ``mask = ~valid``) for numeric and boolean numpy columns,
    built from their buffers: ``pa.array`` imports pandas to ask whether its input is a
    pandas object (0.2 s of every run's start-up, issue 29).  Other columns go to
    ``pa.array``.  The same Arrow arrays (tested against ``pa.array``).
    """
    a = np.asarray(values)
    bitmap = None if valid is None else pa.py_buffer(np.packbits(valid, bitorder="little"))
    if a.ndim == 1 and a.dtype.kind == "b":
        data = pa.py_buffer(np.packbits(a, bitorder="little"))
        return pa.Array.from_buffers(pa.bool_(), len(a), [bitmap, data])
    key = a.dtype.str[1:]
    if a.ndim == 1 and key in _PRIMITIVE and a.dtype.byteorder in "=|<":
        typ = getattr(pa, _PRIMITIVE[key])()
        return pa.Array.from_buffers(typ, len(a), [bitmap, pa.py_buffer(np.ascontiguousarray(a))])
    return pa.array(values) if valid is None else pa.array(values, mask=~valid)


def write_tables(out: Path, tables: dict[str, Any], origin: AnyOrigin | None = None) -> None:
    """The pyarrow Tables (``uavs``, ``emitters``, ``tracks``, ``detections``) as Parquet files
    in ``out``, each column with its unit and description (:func:`hmpc.io.columns.annotate`;
    with an ``origin``, the geodetic columns a table lacks are added).
    """
    import pyarrow.parquet as pq

    for name, tab in tables.items():
        if name in COLUMNS:
            tab = annotate(name, tab, origin)
        pq.write_table(tab, out / f"{name}.parquet")


def write_json(path: Path, data: Any) -> None:
    """Pretty JSON, written to a temporary name then renamed (no half-written files)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)


def check_out_dir(out: Path, force: bool, option: str = "--out",
                  inputs: tuple[Path, ...] = ()) -> None:
    """Raise :class:`OutputDirError` unless ``out`` may receive a new directory.

    ``out`` may be missing or an empty directory; an existing non-empty directory only with
    ``force`` (it is then replaced whole), and never one that holds one of the run's
    ``inputs`` (replacing it would delete them); anything else (a file) never.
    """
    if not (out.exists() or out.is_symlink()):
        return
    if not out.is_dir():
        raise OutputDirError(f"{option}: {out} exists and is not a directory")
    here = Path.cwd().resolve()
    if out.resolve() == here or out.resolve() in here.parents:
        raise OutputDirError(
            f"{option}: {out} is the current directory or one of its parents; it cannot be "
            "replaced"
        )
    root = out.resolve()
    for path in inputs:
        if root == path.resolve() or root in path.resolve().parents:
            raise OutputDirError(
                f"{option}: {out} holds {path}, an input of this run; --force would delete it "
                "(choose another directory)")
    if not force and any(out.iterdir()):
        raise OutputDirError(
            f"{option}: {out} exists and is not empty; use --force to replace it whole, or "
            "choose another directory"
        )


def _sibling(out: Path, tag: str) -> Path:
    return out.parent / f".{out.name}.{os.getpid()}-{secrets.token_hex(4)}.{tag}"


def clean_stale(out: Path) -> list[Path]:
    """Remove the temporary siblings of ``out`` (``.<name>.<pid>-<hex>.partial`` or
    ``.old``) that a process which no longer exists left behind (killed by SIGKILL, or
    the machine went down); returns them.  A sibling whose process is alive, or whose pid
    is now another live process, is kept (the safe side of pid reuse).
    """
    pattern = re.compile(rf"^\.{re.escape(out.name)}\.(\d+)-[0-9a-f]{{8}}\.(partial|old)$")
    removed: list[Path] = []
    try:
        siblings = list(out.parent.iterdir())
    except OSError:
        return removed
    for path in siblings:
        m = pattern.match(path.name)
        if m is None or _alive(int(m.group(1))):
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (signal 0; a process of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


@contextmanager
def out_lock(out: Path, option: str = "--out") -> Iterator[None]:
    """Hold ``.<name>.lock`` beside ``out`` (an exclusive ``flock``) for the block: a second
    run into the same ``out`` is refused while the first writes it (two ``--force`` runs
    both exited 0 before, the last one winning).  The file is removed at the end.  Where
    ``fcntl`` does not exist (Windows) nothing is locked.

    Raises
    ------
    OutputDirError
        Another process holds the lock.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path = out.parent / f".{out.name}.lock"
    with suppress(OSError):
        out.parent.mkdir(parents=True, exist_ok=True)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:
            yield  # a folder we cannot write into: the staging reports it
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputDirError(
                f"{option}: {out} is being written by another hmpc run (it holds {path}); "
                "wait for it, or choose another directory") from None
        # the holder before us may have removed the file between our open and our lock:
        # then we hold a lock on a file nobody else will see, so start again
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        yield
    finally:
        with suppress(OSError):
            path.unlink()
        os.close(fd)


@contextmanager
def staged_dir(out: Path, force: bool, option: str = "--out") -> Iterator[Path]:
    """A temporary folder beside ``out``, renamed to ``out`` when the block ends normally.

    The check of :func:`check_out_dir` comes first, then the temporary siblings that dead
    processes left beside ``out`` are removed (:func:`clean_stale`).  With ``force`` an
    existing ``out`` is replaced whole (no file of an older run survives).  On any
    exception, KeyboardInterrupt included, the temporary folder is removed and ``out`` is
    left as it was.

    Yields
    ------
    Path
        The temporary folder to write into (``.<name>.<pid>-<random>.partial``, created with
        the process's umask).
    """
    check_out_dir(out, force, option)
    out = Path(os.path.abspath(out))  # "." and "x/.." have no name to put a sibling beside
    with out_lock(out, option):
        clean_stale(out)
        tmp = _sibling(out, "partial")
        try:
            tmp.mkdir(parents=True)
        except OSError as err:
            raise OutputDirError(f"{option}: cannot create a folder beside {out} "
                                 f"({err})") from None
        try:
            yield tmp
            _move_into_place(tmp, out, force, option)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise


@contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM received in the block take effect once it is done.

    The previous handlers are put back and the first signal held is raised again.  Outside
    the main thread (where handlers cannot be set) nothing is held.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in held}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        if pending:
            signal.raise_signal(pending[0])


def _move_into_place(tmp: Path, out: Path, force: bool, option: str) -> None:
    # A signal between the two renames would leave no DIR at all: hold it until both are done.
    with _signals_held():
        if not (out.exists() or out.is_symlink()):
            tmp.rename(out)
            return
        check_out_dir(out, force, option)  # it may have changed while the command ran
        old = _sibling(out, "old")
        out.rename(old)
        try:
            tmp.rename(out)
        except OSError:
            old.rename(out)
            raise
    if old.is_dir() and not old.is_symlink():
        shutil.rmtree(old, ignore_errors=True)
    else:
        old.unlink()
