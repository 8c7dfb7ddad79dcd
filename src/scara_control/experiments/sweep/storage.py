"""The output folder of a sweep: chunk files, the manifest, the lock, and the final table.

* ``OUT/chunks/chunk-<index>.parquet``: one file per chunk, written atomically (a temporary file
  beside it, then a rename) by the client as the chunk finishes, so a killed sweep leaves only
  complete chunks;
* ``OUT/sweep.json``: the manifest (:meth:`~.definition.Sweep.manifest`); a resumed sweep must
  match it, key by key;
* ``OUT/sweep.lock``: held (an OS file lock, released by the OS if the process dies) while a
  sweep writes to the folder, so a second sweep on the same folder is refused at once instead of
  computing chunks twice and deleting the first one's temporary files.
"""

from __future__ import annotations

import json
import os
import sys
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from scara_control.experiments.config.schema import ConfigError, is_number
from scara_control.experiments.sweep.definition import MANIFEST_FORMAT, Chunk, Sweep

__all__ = ["CHUNK_DIR", "LOCK_FILE", "MANIFEST_FILE", "SweepLock", "atomic_write_bytes", "chunk_path",
           "collect_runs", "prepare_output", "write_frame", "write_json"]

MANIFEST_FILE = "sweep.json"
CHUNK_DIR = "chunks"
LOCK_FILE = "sweep.lock"


# ============================================================================ the lock
class SweepLock:
    """An exclusive lock on a sweep's output folder (``OUT/sweep.lock``), as a context manager.

    ``flock`` (``msvcrt.locking`` on Windows) on the lock file: a second process is refused with a
    :class:`ConfigError` naming the holder's pid; a process that dies releases it. The file is
    removed on release (and a lock taken on a file removed meanwhile is taken again).
    """

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> None:
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            if not _try_lock(fd):
                holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() if hasattr(os, "pread") else "?"
                os.close(fd)
                raise ConfigError(f"{self.path.parent}: another sweep (pid {holder or '?'}) is writing to this folder; "
                                  "wait for it to finish, or choose another --out")
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed the file between our open and our lock: take the new one
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        self._fd = fd

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)  # closing releases the lock
            self._fd = None

    def __enter__(self) -> SweepLock:
        self.acquire()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


def _try_lock(fd: int) -> bool:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


# ============================================================================ files
def chunk_path(out: Path, index: int) -> Path:
    return out / CHUNK_DIR / f"chunk-{index}.parquet"


def _existing_chunks(out: Path) -> list[Path]:
    folder = out / CHUNK_DIR
    return sorted(folder.glob("chunk-*.parquet")) if folder.is_dir() else []


def atomic_write_bytes(path: Path, write: Callable[[Any], None]) -> Path:
    """Write through ``write(file)`` into a temporary file beside ``path``, then rename it."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def write_frame(path: Path, df: Any) -> Path:
    """A DataFrame as Parquet, atomically."""
    return atomic_write_bytes(path, lambda fh: df.to_parquet(fh, index=False))


def write_json(path: Path, data: Any) -> Path:
    """Indented JSON, atomically."""
    text = json.dumps(data, indent=2) + "\n"
    return atomic_write_bytes(path, lambda fh: fh.write(text.encode("utf-8")))


def _read_chunk(path: Path, chunk: Chunk, columns: list[str]) -> Any | None:
    """The chunk's rows if ``path`` is a complete chunk file of exactly its runs, else None."""
    import pandas as pd

    try:
        df = pd.read_parquet(path)
    except Exception:  # noqa: BLE001 - any unreadable file is simply recomputed
        return None
    if list(df.columns) != columns or df["run_id"].tolist() != list(chunk.run_ids):
        return None
    return df


# ============================================================================ the manifest
def _first_difference(a: Any, b: Any, path: str = "") -> tuple[str, Any, Any] | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            sub = f"{path}.{k}" if path else k
            if k not in a or k not in b:
                return sub, a.get(k, "<absent>"), b.get(k, "<absent>")
            d = _first_difference(a[k], b[k], sub)
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    same = (a == b and type(a) is type(b)) or (is_number(a) and is_number(b) and a == b)
    return None if same else (path, a, b)


def _short(v: Any) -> str:
    text = "absent" if v == "<absent>" else json.dumps(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_manifest(out: Path, sweep: Sweep) -> None:
    path = out / MANIFEST_FILE
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{out}: has chunk files but no {MANIFEST_FILE}, so they cannot be checked against this "
                          "sweep; use --force to start over") from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: unreadable manifest ({exc}); use --force to start over") from None
    new = sweep.manifest()
    if not isinstance(old, dict) or old.get("format") != MANIFEST_FORMAT:
        raise ConfigError(f"{path}: not a manifest of this version of scara sweep; use --force to start over")
    tail = "; resume with the same config and --set options, or use --force to start over"
    diff = _first_difference(old.get("config"), new["config"])
    if diff:
        key, was, now = diff
        raise ConfigError(f"{out} holds a different sweep: {key or 'the config'} is {_short(was)} there and "
                          f"{_short(now)} here{tail}")
    for field in ("columns", "n_runs", "n_chunks", "chunk_size", "seed", "sampler", "parameters", "controllers"):
        if old.get(field) != new[field]:
            raise ConfigError(f"{out} holds a different sweep: {field} differs ({_short(old.get(field))} there, "
                              f"{_short(new[field])} here){tail}")


def prepare_output(out: Path, sweep: Sweep, *, resume: bool, force: bool) -> dict[int, Any]:
    """Check or clear the folder (locked by the caller); return the valid chunks already there
    (resume), by index."""
    existing = _existing_chunks(out)
    folder = out / CHUNK_DIR
    if folder.is_dir():
        for tmp in folder.glob(".chunk-*.tmp"):  # left by a killed client (the lock says none is running)
            tmp.unlink()
    found: dict[int, Any] = {}
    if existing and not resume and not force:
        raise ConfigError(f"{out} already holds {len(existing)} chunk file(s) of a sweep; use --resume to continue "
                          "it or --force to start over")
    if force:
        for p in existing:
            p.unlink()
        existing = []
    if resume and existing:
        _check_manifest(out, sweep)
        columns = sweep.columns()
        chunks = sweep.chunks()
        for p in existing:
            stem = p.name[len("chunk-"):-len(".parquet")]
            index = int(stem) if stem.isdigit() else -1
            df = _read_chunk(p, chunks[index], columns) if 0 <= index < len(chunks) else None
            if df is None:
                sys.stderr.write(f"scara: warning: {p} is incomplete or not part of this sweep; it is run again\n")
                p.unlink()
            else:
                found[index] = df
    folder.mkdir(parents=True, exist_ok=True)
    write_json(out / MANIFEST_FILE, sweep.manifest())
    return found


def collect_runs(out: Path, sweep: Sweep) -> Any:
    """Every chunk file, checked, as one table sorted by run_id."""
    import pandas as pd

    columns = sweep.columns()
    frames = []
    for chunk in sweep.chunks():
        df = _read_chunk(chunk_path(out, chunk.index), chunk, columns)
        if df is None:
            raise ConfigError(f"{chunk_path(out, chunk.index)}: missing or invalid after the sweep (was the folder "
                              "changed meanwhile?); run again with --resume")
        frames.append(df)
    runs = pd.concat(frames, ignore_index=True).sort_values("run_id", kind="stable").reset_index(drop=True)
    if runs["run_id"].tolist() != list(range(sweep.n_runs)):
        raise ConfigError(f"{out}: the chunks do not hold every run exactly once")  # pragma: no cover
    return runs
