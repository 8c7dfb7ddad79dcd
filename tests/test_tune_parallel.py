"""scara tune in several processes: a study killed mid-run (SIGKILL) and resumed gives exactly the
requested number of trials, none lost, none repeated; two processes share one storage; --workers."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pandas as pd

from test_tune_common import TINY, load_study, scara, write

# Longer trials than TINY's (so that a kill lands inside one): 0.6 s runs, 6 training samples.
SLOW = (TINY.replace("t_final = 0.2", "t_final = 0.6").replace("samples = 3", "samples = 6")
        .replace("holdout_samples = 4", "holdout_samples = 3").replace("validate_pareto = 2", "validate_pareto = 0"))


def _trial_table(study, before: str | None) -> str:
    """Every trial (number, state, params, user attributes but the result), for a failure message."""
    rows = [f"{t.number} {t.state.name} {sorted(t.params.items())} "
            f"{ {k: v for k, v in t.user_attrs.items() if k != 'result'} } {t.system_attrs.get('fixed_params')}"
            for t in study.get_trials(deepcopy=False)]
    return ("" if before is None else f"before --resume:\n{before}\nafter:\n") + "\n".join(rows)


def _complete_params(study) -> list[tuple]:
    import optuna

    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    return [tuple(sorted(t.params.items())) for t in done]


def test_killed_then_resumed_gives_exactly_the_requested_trials(tmp_path):
    import optuna

    TS = optuna.trial.TrialState
    path = write(tmp_path, SLOW.replace("trials = 6", "trials = 10"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "scara_control.cli", "tune", str(path), "--out", str(out),
                             "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONWARNINGS": "ignore"})
    storage = out / "study.journal"
    running_at_kill: list[int] = []
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if storage.exists():
                try:
                    trials = load_study(storage).get_trials(deepcopy=False)
                except (KeyError, ValueError):  # the study is being created
                    trials = []
                done = sum(t.state == TS.COMPLETE for t in trials)
                running = [t.number for t in trials if t.state == TS.RUNNING and t.user_attrs.get("owner")]
                if done >= 3 and running:
                    proc.send_signal(signal.SIGKILL)
                    running_at_kill = running
                    break
            time.sleep(0.01)
    finally:
        if proc.poll() is None and not running_at_kill:
            proc.kill()
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    assert running_at_kill, "the study was never caught with a running trial"
    study = load_study(storage)
    n_before = len(_complete_params(study))
    assert n_before < 10
    left = [t for t in study.get_trials(deepcopy=False) if t.state == TS.RUNNING]
    assert [t.number for t in left] == running_at_kill  # the killed process left its trial RUNNING

    res = scara("tune", str(path), "--out", str(out), "--quiet", "--resume")
    assert res.returncode == 0, res.stderr
    study = load_study(storage)
    params = _complete_params(study)
    assert len(params) == 10  # exactly the requested total
    assert len(set(params)) == 10  # none repeated
    trials = {t.number: t for t in study.get_trials(deepcopy=False)}
    assert not any(t.state == TS.RUNNING for t in trials.values())
    for n in running_at_kill:  # none lost: the interrupted gains ran again, as a new trial
        assert trials[n].state == TS.FAIL
        retry = [t for t in trials.values() if t.user_attrs.get("retry_of") == n]
        assert len(retry) == 1 and retry[0].state == TS.COMPLETE and retry[0].params == trials[n].params
    table = pd.read_parquet(out / "trials.parquet")
    reason = table.loc[table["number"] == running_at_kill[0], "reason"].iloc[0]
    assert reason.startswith("left running by a process that stopped; run again as trial")


def test_two_processes_share_one_storage(tmp_path):
    import optuna

    path = write(tmp_path, SLOW.replace("trials = 6", "trials = 24"))
    storage = tmp_path / "shared.journal"
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    procs = [subprocess.Popen([sys.executable, "-m", "scara_control.cli", "tune", str(path), "--out",
                               str(tmp_path / f"out{k}"), "--storage", f"journal:{storage}", "--resume", "--quiet"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env) for k in range(2)]
    for p in procs:
        p.wait(timeout=400)
        assert p.returncode == 0, p.stderr.read().decode()
    study = load_study(storage)
    params = _complete_params(study)
    assert len(params) == 24 and len(set(params)) == 24  # none lost, none duplicated
    trials = study.get_trials(deepcopy=False)
    owners = {t.user_attrs["owner"]["pid"] for t in trials if t.state == optuna.trial.TrialState.COMPLETE}
    assert owners == {p.pid for p in procs}  # both processes ran trials
    for t in trials:  # any other trial is a surplus one (both asked for the last), told FAIL unevaluated
        if t.state != optuna.trial.TrialState.COMPLETE:
            assert t.state == optuna.trial.TrialState.FAIL and "surplus" in t.user_attrs
    assert sum(t.user_attrs.get("baseline", False) for t in trials) == 1  # enqueued once, by the creator


def test_worker_processes(tmp_path):
    import optuna

    path = write(tmp_path, SLOW.replace("trials = 6", "trials = 10"))
    out = tmp_path / "out"
    res = scara("tune", str(path), "--out", str(out), "--quiet", "--workers", "2")
    assert res.returncode == 0, res.stderr
    study = load_study(out / "study.journal")
    params = _complete_params(study)
    assert len(params) == 10 and len(set(params)) == 10
    owners = {t.user_attrs["owner"]["pid"] for t in study.get_trials(deepcopy=False,
                                                                       states=(optuna.trial.TrialState.COMPLETE,))}
    assert len(owners) == 2


def test_ctrl_c_closes_the_running_trial_and_queues_its_gains(tmp_path):
    import optuna

    TS = optuna.trial.TrialState
    path = write(tmp_path, SLOW.replace("trials = 6", "trials = 10"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "scara_control.cli", "tune", str(path), "--out", str(out),
                             "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONWARNINGS": "ignore"})
    storage = out / "study.journal"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            trials = load_study(storage).get_trials(deepcopy=False) if storage.exists() else []
        except (KeyError, ValueError):
            trials = []
        if sum(t.state == TS.COMPLETE for t in trials) >= 2:
            proc.send_signal(signal.SIGINT)
            break
        time.sleep(0.02)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err.decode()
    assert "continue with --resume" in err.decode()
    study = load_study(storage)
    # the trial being evaluated is closed (a Ctrl-C inside Optuna's own ask() may leave one RUNNING,
    # with no owner yet: --resume reclaims that one)
    assert not [t for t in study.get_trials(deepcopy=False) if t.state == TS.RUNNING and "owner" in t.user_attrs]
    stopped = [t for t in study.get_trials(deepcopy=False) if "interrupted" in t.user_attrs]
    assert all(t.state == TS.FAIL for t in stopped)
    before_resume = _trial_table(study, None)
    assert scara("tune", str(path), "--out", str(out), "--quiet", "--resume").returncode == 0
    study = load_study(storage)
    params = _complete_params(study)
    # seen once (not reproduced in 36 runs since): 10 COMPLETE with 9 distinct gain sets; the table
    # of trials says which path ran a set twice
    assert len(params) == 10 and len(set(params)) == 10, _trial_table(study, before_resume)
    for t in stopped:  # its gains were queued again and ran after the resume
        retry = [w for w in study.get_trials(deepcopy=False) if w.user_attrs.get("retry_of") == t.number]
        assert len(retry) == 1 and retry[0].state == TS.COMPLETE and retry[0].params == t.params


def test_stale_trials(monkeypatch):
    """Who owns a running trial: this host's live process, a dead one, another host's fresh or old lease."""
    import datetime as dt
    import socket
    from types import SimpleNamespace

    from scara_control.experiments.tune import storage as ST

    now = dt.datetime.now()

    def trial(owner=None, alive_at=None, started=now):
        attrs = {} if owner is None else {"owner": owner}
        if alive_at is not None:
            attrs["alive_at"] = alive_at
        return SimpleNamespace(user_attrs=attrs, datetime_start=started)

    me = ST.owner()
    assert not ST.is_stale(trial(me))
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    assert ST.is_stale(trial({"host": socket.gethostname(), "pid": int(dead.stdout), "start": None}))
    assert ST.is_stale(trial({**me, "start": "1"}))  # the pid was reused by another process
    far = {"host": "another-host", "pid": 1, "start": "5"}
    assert not ST.is_stale(trial(far, alive_at=time.time() - 10))
    assert ST.is_stale(trial(far, alive_at=time.time() - ST.LEASE_S - 1))
    assert not ST.is_stale(trial(far, started=now - dt.timedelta(seconds=30)))
    assert ST.is_stale(trial(far, started=now - dt.timedelta(seconds=ST.LEASE_S + 1)))
    assert not ST.is_stale(trial(None))
    assert ST.is_stale(trial(None, started=now - dt.timedelta(seconds=ST.UNOWNED_GRACE_S + 1)))
