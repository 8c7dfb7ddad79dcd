"""Where a tuning study lives: an Optuna storage from ``--storage`` (or the default journal file),
and who owns each running trial.

``--storage`` takes

* nothing: a journal file ``OUT/study.journal`` (Optuna's :class:`~optuna.storages.JournalStorage`
  with a file backend), safe with several worker processes on one machine;
* ``journal:PATH`` or a path (not ending in ``.db``/``.sqlite``): a journal file there;
* a path ending in ``.db`` or ``.sqlite``, or ``sqlite:///PATH``: SQLite;
* any other SQLAlchemy URL Optuna's :class:`~optuna.storages.RDBStorage` takes
  (``postgresql://user@host/db``, ``mysql+pymysql://...``): a database several machines share;
* ``redis://HOST:PORT/DB``: a journal on Redis (needs the ``redis`` package);
* ``grpc://HOST:PORT``: an Optuna gRPC storage proxy (``optuna.storages.run_grpc_proxy_server``).

The journal file is locked with ``fcntl.flock`` (where the system has it): the kernel releases
that lock when its process dies, so a killed worker never leaves a stale lock (Optuna's own
lock files wait out a 30 s grace period).

Each trial records its owner (host, process id and the process's start time) when it starts and
refreshes a lease while it runs; :func:`is_stale` tells a trial left RUNNING by a process that no
longer exists (on this host: at once; elsewhere: when its lease has expired).
"""

from __future__ import annotations

import datetime as _dt
import os
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scara_control.experiments.config import ConfigError

__all__ = ["StorageSpec", "parse_storage", "owner", "is_stale", "LEASE_S", "DEFAULT_STORAGE_FILE",
           "OWNER_ATTR", "ALIVE_ATTR"]

DEFAULT_STORAGE_FILE = "study.journal"
OWNER_ATTR = "owner"
ALIVE_ATTR = "alive_at"
LEASE_S = 120.0
"""A running trial whose owner is on another host is stale when its lease (refreshed every
:data:`LEASE_REFRESH_S`) is older than this, s."""
LEASE_REFRESH_S = 20.0
UNOWNED_GRACE_S = 30.0
"""A running trial that has recorded no owner this long after it started is stale, s (a live
worker records its owner within milliseconds of creating the trial)."""


class FlockLock:
    """A journal-file lock on ``fcntl.flock``: released by the kernel when its process dies."""

    def __init__(self, path: str) -> None:
        self._path = path + ".flock"
        self._fd: int | None = None
        self._thread_lock = threading.Lock()

    def acquire(self) -> bool:
        import fcntl

        self._thread_lock.acquire()
        fd = os.open(self._path, os.O_CREAT | os.O_RDWR, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)
        self._fd = fd
        return True

    def release(self) -> None:
        import fcntl

        fd, self._fd = self._fd, None
        try:
            if fd is not None:
                fcntl.flock(fd, fcntl.LOCK_UN)
                os.close(fd)
        finally:
            self._thread_lock.release()


@dataclass(frozen=True)
class StorageSpec:
    """A parsed ``--storage``: its ``kind`` and the ``url`` or path it opens."""

    kind: str
    """``"journal-file"``, ``"rdb"``, ``"journal-redis"`` or ``"grpc"``."""
    url: str

    def open(self) -> Any:
        """The Optuna storage (a new connection: open one per process)."""
        import optuna

        try:
            if self.kind == "journal-file":
                from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock

                Path(self.url).parent.mkdir(parents=True, exist_ok=True)
                try:
                    import fcntl  # noqa: F401
                    lock: Any = FlockLock(self.url)
                except ImportError:  # pragma: no cover - not POSIX
                    lock = JournalFileOpenLock(self.url)
                return optuna.storages.JournalStorage(JournalFileBackend(self.url, lock_obj=lock))
            if self.kind == "journal-redis":
                from optuna.storages.journal import JournalRedisBackend

                return optuna.storages.JournalStorage(JournalRedisBackend(self.url))
            if self.kind == "grpc":
                host, _, port = self.url.removeprefix("grpc://").rpartition(":")
                return optuna.storages.GrpcStorageProxy(host=host, port=int(port))
            if self.url.startswith("sqlite:///"):
                Path(self.url.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
            return optuna.storages.RDBStorage(self.url, engine_kwargs=_engine_kwargs(self.url))
        except ImportError as exc:
            what = f"the package {exc.name!r}" if exc.name else "a package that is not installed"
            raise ConfigError(f"--storage {self.url}: needs {what} ({' '.join(str(exc).split())[:160]})") from None
        except ConfigError:
            raise
        except Exception as exc:  # noqa: BLE001 - any driver's error: one line naming the storage
            raise ConfigError(f"--storage {self.url}: cannot open it ({type(exc).__name__}: "
                              f"{' '.join(str(exc).split())[:200]})") from None

    def describe(self) -> str:
        what = {"journal-file": "journal file", "rdb": "database", "journal-redis": "Redis journal",
                "grpc": "gRPC storage proxy"}[self.kind]
        return f"{what} {self.url}"


def _engine_kwargs(url: str) -> dict[str, Any]:
    # SQLite: wait for a busy database instead of failing (several worker processes).
    return {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}


def parse_storage(storage: str | None, out_dir: Path) -> StorageSpec:
    """The storage of ``--storage`` (module docstring); the default lives in ``out_dir``."""
    if storage is None:
        return StorageSpec("journal-file", str((out_dir / DEFAULT_STORAGE_FILE).absolute()))
    text = storage.strip()
    if not text:
        raise ConfigError("--storage: expected a storage URL or a file, got an empty string")
    if text.startswith("journal:"):
        path = text.removeprefix("journal:").removeprefix("//")
        if not path:
            raise ConfigError("--storage journal:PATH: the path is missing")
        return StorageSpec("journal-file", str(Path(path).absolute()))
    if text.startswith(("redis://", "rediss://")):
        return StorageSpec("journal-redis", text)
    if text.startswith("grpc://"):
        host, _, port = text.removeprefix("grpc://").rpartition(":")
        if not host or not port.isdigit():
            raise ConfigError(f"--storage {text}: expected grpc://HOST:PORT")
        return StorageSpec("grpc", text)
    if "://" in text:
        return StorageSpec("rdb", text)
    if Path(text).suffix.lower() in (".db", ".sqlite", ".sqlite3"):
        return StorageSpec("rdb", f"sqlite:///{Path(text).absolute()}")
    return StorageSpec("journal-file", str(Path(text).absolute()))


# ============================================================================ owners
def _start_time(pid: int) -> str | None:
    """The start time of process ``pid`` (clock ticks since boot, from /proc), or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rfind(")") + 2:].split()
    return fields[19] if len(fields) > 19 else None


def _state(pid: int) -> str | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat[stat.rfind(")") + 2:].split()[0]


def owner() -> dict[str, Any]:
    """This process as the owner of a trial: host, pid and the process's start time."""
    pid = os.getpid()
    return {"host": socket.gethostname(), "pid": pid, "start": _start_time(pid)}


def _alive(who: dict[str, Any]) -> bool | None:
    """Whether the owner process still runs: True or False on this host, None elsewhere."""
    if who.get("host") != socket.gethostname():
        return None
    pid = int(who.get("pid", -1))
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    if _state(pid) == "Z":  # exited, not yet reaped
        return False
    start = who.get("start")
    now = _start_time(pid)
    return not (start is not None and now is not None and start != now)


def _age(since: _dt.datetime | None) -> float:
    if since is None:
        return 0.0
    return (_dt.datetime.now() - since).total_seconds()


def is_stale(trial: Any) -> bool:
    """A RUNNING trial whose owner is gone: a process of this host that no longer exists, or a
    lease older than :data:`LEASE_S`; a trial that never recorded an owner, after
    :data:`UNOWNED_GRACE_S`."""
    who = trial.user_attrs.get(OWNER_ATTR)
    if who is None:
        return _age(trial.datetime_start) > UNOWNED_GRACE_S
    alive = _alive(who)
    if alive is not None:
        return not alive
    last = trial.user_attrs.get(ALIVE_ATTR)
    age = time.time() - float(last) if last is not None else _age(trial.datetime_start)
    return age > LEASE_S


class Lease:
    """While a trial runs, refresh its lease (``alive_at``) every :data:`LEASE_REFRESH_S` in a thread."""

    def __init__(self, trial: Any) -> None:
        self._trial = trial
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(LEASE_REFRESH_S):
            try:
                self._trial.set_user_attr(ALIVE_ATTR, time.time())
            except Exception:  # noqa: BLE001 - the trial has finished meanwhile
                return

    def __enter__(self) -> Lease:
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()
