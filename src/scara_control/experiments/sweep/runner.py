"""Running a sweep: every chunk not yet done, on a Dask cluster or in this process, then the report.

:func:`run_chunk` is the unit of work: a pure function (config text, ``--set`` overrides, run ids
of one controller) -> a :class:`pandas.DataFrame` of one row per run. :func:`run_sweep` runs the
chunks, writes each one atomically as it finishes (by the client only, :mod:`.storage`), and at
the end ``runs.parquet``, ``summary.csv``/``.md``, figures and ``report.html`` (:mod:`.report`).
``resume=True`` keeps the valid chunks already written, so an interrupted sweep continues
without losing or repeating runs.

The local Dask cluster listens on loopback only (``127.0.0.1``: its scheduler, workers and
nannies) and starts no dashboard unless ``dashboard=True``. ``scheduler=ADDRESS`` connects to a
running scheduler: Dask's protocol pickles, so that scheduler and its workers run whatever code
they are sent and the client trusts what they send back. Use only a cluster of your own.
"""

from __future__ import annotations

import logging
import os
import sys
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scara_control.experiments.config.schema import ConfigError
from scara_control.experiments.interrupt import POLL_S, DeferredInterrupt, call_interruptibly
from scara_control.experiments.sweep.definition import Chunk, Sweep, load_sweep_text
from scara_control.experiments.sweep.storage import (
    CHUNK_DIR,
    SweepLock,
    chunk_path,
    collect_runs,
    prepare_output,
    write_frame,
)

__all__ = ["SweepOutput", "run_chunk", "run_sweep"]


def run_chunk(text: str, run_ids: Sequence[int], *, source: str = "<string>",
              overrides: Mapping[str, Any] | None = None, n_threads: int | None = None) -> Any:
    """Rows of the runs ``run_ids`` (one controller) of the sweep in ``text``: a pure function.

    This is what a Dask worker runs: it needs only the config text and ``overrides``, builds
    each run's experiment, runs one :func:`~scara_control.sim.batch.simulate_batch` per control
    law and returns a :class:`pandas.DataFrame` with the columns of :meth:`Sweep.columns`.
    ``n_threads``: threads of ``simulate_batch`` (1 inside a Dask worker).
    """
    sweep = load_sweep_text(text, source, overrides=overrides, check_samples=False)
    return sweep.run_chunk(run_ids, n_threads=n_threads)


@dataclass(frozen=True)
class SweepOutput:
    """What :func:`run_sweep` produced."""

    sweep: Sweep
    out_dir: Path
    runs: Any
    """All rows (a :class:`pandas.DataFrame`, sorted by run_id)."""
    summary: Any
    """Per controller, metric and joint: n, mean, std, p5, p50, p95 (a DataFrame)."""
    paths: tuple[Path, ...]
    """Files written at the end (runs.parquet, summaries, figures, report)."""
    chunks_run: int
    chunks_resumed: int
    wall_time_s: float

    @property
    def failure_rate(self) -> dict[str, float]:
        """Fraction of diverged runs per controller."""
        runs = self.runs
        return {c: float((runs.loc[runs["controller"] == c, "status"] != "ok").mean())
                for c in self.sweep.controller_names}


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _check_where(scheduler: str | None, workers: int | None, local: bool, dashboard: bool) -> None:
    if local and scheduler:
        raise ConfigError("--local runs the sweep in this process; it cannot be combined with --scheduler")
    if workers is not None and (local or scheduler):
        raise ConfigError("--workers sets the size of the local Dask cluster; it cannot be combined with "
                          + ("--local" if local else "--scheduler"))
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"--workers must be a positive integer, got {workers!r}")
    if dashboard and (local or scheduler):
        raise ConfigError("--dashboard starts the dashboard of the local Dask cluster; it cannot be combined with "
                          + ("--local" if local else "--scheduler (the scheduler serves its own dashboard)"))


def run_sweep(sweep: Sweep, out_dir: str | Path | None = None, *, scheduler: str | None = None,
              workers: int | None = None, local: bool = False, resume: bool = False, force: bool = False,
              quiet: bool = False, dashboard: bool = False) -> SweepOutput:
    """Run every chunk of ``sweep`` not yet done and write the results (module docstring).

    Parameters
    ----------
    out_dir : path, optional
        Output folder (default: the config's ``[output] dir``). Locked while the sweep runs: a
        second sweep on the same folder is refused.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); its workers need
        scara-control installed. It is trusted to run code (Dask pickles). Default: a local
        cluster of ``workers`` processes (default: one per CPU), one thread each, on loopback.
    local : bool
        Run the chunks in this process (threads), without Dask.
    resume : bool
        Keep the chunks already written (checked against ``sweep.json``) and run the rest.
    force : bool
        Delete chunks already written and start over.
    quiet : bool
        No progress bar and no summary.
    dashboard : bool
        Serve the local cluster's Dask dashboard (on 127.0.0.1, a free port, printed).
    """
    start = time.perf_counter()
    _check_where(scheduler, workers, local, dashboard)
    if resume and force:
        raise ConfigError("use either --resume (continue the sweep in the folder) or --force (start over), not both")
    out = Path(sweep.experiment.output["dir"] if out_dir is None else out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    with SweepLock(out):
        done = prepare_output(out, sweep, resume=resume, force=force)
        chunks = sweep.chunks()
        pending = [c for c in chunks if c.index not in done]
        if not quiet:
            where = ("in this process" if local else f"on the Dask scheduler {scheduler}" if scheduler
                     else f"on a local Dask cluster of {workers or _cpus()} workers")
            resumed = f"; {len(done)} already done" if done else ""
            print(f"sweep {sweep.name}: {sweep.n_runs} runs ({sweep.n_samples} samples x "
                  f"{len(sweep.controller_names)} controllers) in {len(chunks)} chunks{resumed}; {where}")
        written = 0
        try:
            with _progress(sweep.name, len(chunks), len(done), quiet) as advance:
                def finished(chunk: Chunk, df: Any) -> None:
                    nonlocal written
                    write_frame(chunk_path(out, chunk.index), df)
                    written += 1
                    advance()

                if pending and local:
                    for chunk in pending:
                        finished(chunk, call_interruptibly(
                            run_chunk, sweep.text, chunk.run_ids, source=sweep.source, overrides=sweep.overrides,
                            n_threads=_cpus()))
                elif pending:
                    _run_on_dask(sweep, pending, finished, scheduler=scheduler, workers=workers or _cpus(),
                                 dashboard=dashboard, quiet=quiet)
        except KeyboardInterrupt:
            n = len(done) + written
            raise KeyboardInterrupt(f"sweep {sweep.name}: {n} of {len(chunks)} chunks are in {out / CHUNK_DIR}; "
                                    "continue with --resume") from None

        from scara_control.experiments.sweep import report

        runs = collect_runs(out, sweep)
        runs_path = write_frame(out / "runs.parquet", runs)
        summary, paths = report.write_outputs(sweep, runs, out, wall_time_s=time.perf_counter() - start)
    wall = time.perf_counter() - start
    result = SweepOutput(sweep, out, runs, summary, (runs_path, *paths), written, len(done), wall)
    if not quiet:
        report.print_summary(result)
    return result


class _progress:
    """A rich progress bar of chunks (disabled when quiet); the context value advances it."""

    def __init__(self, name: str, total: int, completed: int, quiet: bool) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("chunks"), TimeElapsedColumn())
        self._progress = Progress(*columns, disable=quiet)
        self._args = (name, total, completed)

    def __enter__(self) -> Callable[[], None]:
        self._progress.__enter__()
        name, total, completed = self._args
        task = self._progress.add_task(f"sweep {name}", total=total, completed=completed)
        return lambda: self._progress.advance(task)

    def __exit__(self, *exc: Any) -> None:
        self._progress.__exit__(*exc)


def _local_cluster(workers: int, dashboard: bool) -> Any:
    """A Dask cluster of ``workers`` processes on loopback. Its scheduler and workers always open an
    HTTP server (distributed has no switch for it); without ``dashboard`` it gets a free loopback
    port (not 8787) and serves no routes at all, so nothing but the cluster's own ports listens."""
    import dask
    from distributed import LocalCluster

    common = {"n_workers": workers, "threads_per_worker": 1, "processes": True, "host": "127.0.0.1",
              "worker_dashboard_address": None, "silence_logs": logging.ERROR}
    if dashboard:
        return LocalCluster(dashboard_address="127.0.0.1:8787", **common)
    with dask.config.set({"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}):
        return LocalCluster(dashboard_address=None, scheduler_kwargs={"dashboard": False,
                                                                      "dashboard_address": "127.0.0.1:0"}, **common)


def _run_on_dask(sweep: Sweep, pending: list[Chunk], finished: Callable[[Chunk, Any], None], *,
                 scheduler: str | None, workers: int, dashboard: bool, quiet: bool) -> None:
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover
        raise ConfigError("a Dask sweep needs dask[distributed]: pip install 'scara-control[sweep]' (or use --local)"
                          ) from None
    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
    else:
        cluster = _local_cluster(workers, dashboard)
        client = Client(cluster)
        if dashboard:
            sys.stderr.write(f"scara: Dask dashboard at {client.dashboard_link}\n")
    token = uuid.uuid4().hex[:8]
    futures: dict[str, Any] = {}
    interrupted = False
    try:
        for chunk in pending:
            fut = client.submit(run_chunk, sweep.text, chunk.run_ids, source=sweep.source, overrides=sweep.overrides,
                                n_threads=1, pure=False, retries=2, key=f"scara-sweep-{token}-chunk-{chunk.index}")
            futures[fut.key] = (fut, chunk)
        with DeferredInterrupt() as stop:  # Ctrl-C is acted on here, never inside the Dask client's own code
            while futures:
                stop.check()
                for key in [k for k, (f, _) in futures.items() if f.done()]:
                    fut, chunk = futures.pop(key)
                    try:
                        df = fut.result()
                    except ImportError as exc:
                        raise ConfigError(f"chunk {chunk.index} failed on a worker: {type(exc).__name__}: {exc} (is "
                                          "scara-control installed where the workers run?)") from None
                    finished(chunk, df)
                    fut.release()
                    stop.check()
                time.sleep(POLL_S)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        if interrupted:  # Ctrl-C: stop at once; the workers may be in a compiled run that ignores signals
            _abandon(client, cluster)
        else:
            for fut, _ in futures.values():
                fut.cancel()
            client.close()
            if cluster is not None:
                cluster.close()


def _abandon(client: Any, cluster: Any) -> None:
    """After Ctrl-C: kill our local cluster's worker processes and close it with a short timeout,
    not waiting for running chunks or cancelling futures one by one (a scheduler does that when
    its client goes). Errors of the closing cluster are ignored: the sweep is being abandoned."""
    if cluster is not None:
        _stop_workers(cluster)
        _quietly(cluster.close, timeout=1)
    _quietly(client.close, timeout=1)


def _quietly(close: Callable[..., Any], **kw: Any) -> None:
    try:
        close(**kw)
    except Exception:  # noqa: BLE001 - see _abandon
        pass


def _stop_workers(cluster: Any) -> None:
    """Kill the worker processes of our local cluster (their nannies' children), which may be in
    the middle of a compiled run that ignores signals."""
    import signal

    for nanny in list(getattr(cluster, "workers", {}).values()):
        pid = getattr(nanny, "pid", None)
        if pid:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
