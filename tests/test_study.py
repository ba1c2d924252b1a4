"""Agent studies (agents.study): the spec, the command line's errors, and the engine's reliability on SQLite and on a
real PostgreSQL server.  The engine tests run real workers (subprocesses of tests/study_worker.py, the real
``agents.study.work`` loop) with a fake training and evaluation: the point is the queue, the heartbeat and the retry,
not the learning.  One smoke test trains and scores for real."""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from agents.study import MAX_FAILURES_IN_A_ROW, MAX_RETRY, create, load_spec, open_storage, open_study, parse_spec, status
from agents.study_report import final_by_slot, report

ROOT = Path(__file__).resolve().parent.parent
WORKER = Path(__file__).with_name("study_worker.py")
PG_BINS = sorted(Path("/usr/lib/postgresql").glob("*/bin/pg_ctl"))
#: generous bounds on waits for subprocesses (never asserted as timings: a slow machine only waits longer)
WAIT_S = 180

FAKE_SPEC = {
    "timesteps": 300,
    "seeds": [0, 1],
    "suite": "quick",
    "entries": [{"name": "alpha", "algo": "sac"}, {"name": "beta", "algo": "td3", "hyperparams": {"noise_std": 0.2}}],
}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("STUDY_HANG", None)
    env.pop("STUDY_BARRIER", None)
    env.pop("STUDY_FAIL", None)
    return env


# --- storages -------------------------------------------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def postgres_url() -> Iterator[str]:
    """A throwaway PostgreSQL server on 127.0.0.1, run as the ``postgres`` user when the tests run as root (the
    server refuses root), in a temporary folder; stopped and removed afterwards."""
    if not PG_BINS:
        pytest.skip("no PostgreSQL server binaries under /usr/lib/postgresql/*/bin")
    bin_dir = PG_BINS[-1].parent
    prefix: list[str] = []
    folder = Path(tempfile.mkdtemp(prefix="gc_env_pg_"))
    if os.geteuid() == 0:
        import pwd

        try:
            pg_user = pwd.getpwnam("postgres")
        except KeyError:
            pytest.skip("running as root and there is no postgres user to run the server as")
        os.chown(folder, pg_user.pw_uid, pg_user.pw_gid)
        prefix = ["runuser", "-u", "postgres", "--"]
    data, port = folder / "data", _free_port()
    subprocess.run(
        [*prefix, str(bin_dir / "initdb"), "-D", str(data), "-A", "trust", "-U", "postgres", "--no-sync"],
        check=True,
        capture_output=True,
    )
    options = f"-p {port} -k {folder} -c listen_addresses=127.0.0.1 -c fsync=off"
    pg_ctl = [*prefix, str(bin_dir / "pg_ctl"), "-D", str(data)]
    subprocess.run([*pg_ctl, "-o", options, "-l", str(folder / "server.log"), "-w", "start"], check=True, capture_output=True)
    try:
        yield f"postgresql://postgres@127.0.0.1:{port}/postgres"  # the driver agents.study picks
    finally:
        subprocess.run([*pg_ctl, "-m", "immediate", "-w", "stop"], capture_output=True)
        shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(params=["sqlite", "postgresql"])
def storage_url(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'runs' / 'studies.db'}"
    return request.getfixturevalue("postgres_url")


def _new_study(url: str, spec: dict | None = None) -> str:
    name = f"t{uuid.uuid4().hex[:10]}"
    create(name, parse_spec(spec or FAKE_SPEC), open_storage(url))
    return name


def _worker(name: str, url: str, marks: Path, heartbeat: int = 1, **env: str) -> subprocess.Popen:
    e = _env()
    e.update(env, STUDY_MARKS=str(marks))
    return subprocess.Popen(
        [sys.executable, str(WORKER), name, url, str(heartbeat)],
        env=e,
        cwd=marks.parent,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _finish(proc: subprocess.Popen) -> tuple[int, str]:
    out, _ = proc.communicate(timeout=WAIT_S)
    return proc.returncode, out


def _trials(name: str, url: str) -> list:
    return open_study(name, open_storage(url)).get_trials(deepcopy=False)


def _complete_slots(trials: list) -> Counter:
    return Counter(t.user_attrs["slot"] for t in trials if t.state.name == "COMPLETE" and "slot" in t.user_attrs)


# --- the spec -------------------------------------------------------------------------------------------------------


def test_shipped_study_compares_five_algorithms_on_one_env_and_budget() -> None:
    spec = load_spec(ROOT / "agents" / "studies" / "algorithms.yml")
    algos = {e.algo for e in spec.entries if e.algo}
    assert {"sac", "td3", "tqc", "crossq", "ppo"} <= algos
    assert len(spec.seeds) >= 3 and spec.suite == "validation"  # three: a trial is minutes on 2 cores
    same = [e for e in spec.entries if e.algo]
    assert len({yaml.safe_dump(e.env_kwargs) for e in same}) == 1, "every algorithm trains on the same env"
    assert spec.timesteps is not None
    assert len(spec.slots()) == len(spec.entries) * len(spec.seeds)
    assert parse_spec(spec.to_dict()) == spec
    load_spec(ROOT / "agents" / "studies" / "smoke.yml")


@pytest.mark.parametrize("keep", [None, "best-acc", "final"])
def test_the_specs_keep_picks_every_entrys_model(keep: str | None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``keep`` applies to every entry alike; without it an entry naming its algo keeps its final model and an
    entry with only a name the recommended configuration's own choice (Args.keep None: best-acc)."""
    import agents.train
    from agents.study import TrialJob, train_job

    seen: dict[str, Any] = {}

    def fake_train(args: Any) -> str:
        seen[args.algo if args.save_as.startswith("named") else "recommended"] = args.keep
        raise RuntimeError("stop here")

    monkeypatch.setattr(agents.train, "train", fake_train)
    data = {"seeds": [0], "entries": [{"name": "named", "algo": "td3"}, {"name": "plain"}]}
    spec = parse_spec({**data, "keep": keep} if keep else data)
    assert spec.keep == keep and parse_spec(spec.to_dict()) == spec
    for entry in spec.entries:
        with pytest.raises(RuntimeError, match="stop here"):
            train_job(TrialJob("s", f"{entry.name}/s0", entry, 0, spec, dict(entry.hyperparams), tmp_path))
    assert seen == ({"td3": "final", "recommended": None} if keep is None else {"td3": keep, "recommended": keep})
    with pytest.raises(ValueError, match="keep 'last'"):
        parse_spec({**data, "keep": "last"})


def test_create_queues_one_trial_per_entry_and_seed_plus_the_search_trials(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 's.db'}"
    spec = dict(FAKE_SPEC)
    spec["entries"] = [
        *FAKE_SPEC["entries"],
        {"name": "tuned", "algo": "sac", "search": {"n_trials": 3, "params": {"learning_rate": {"low": 1e-4, "high": 1e-3}}}},
    ]
    name = _new_study(url, spec)
    trials = _trials(name, url)
    assert all(t.state.name == "WAITING" for t in trials)
    slots = [t.user_attrs["slot"] for t in trials]
    assert sorted(slots) == sorted(["alpha/s0", "alpha/s1", "beta/s0", "beta/s1", "tuned/t0", "tuned/t1", "tuned/t2"])
    with pytest.raises(ValueError, match="exists"):
        create(name, parse_spec(FAKE_SPEC), open_storage(url))


# --- the command line's errors: one line, exit code 2 ----------------------------------------------------------------

BAD_SPECS = {
    "not YAML": "entries: [name: sac\n  - {",
    "not a mapping": "- 1\n- 2\n",
    "no entries": "seeds: [0]\n",
    "unknown key": "seeds: [0]\nentries: [{name: sac}]\nbudget: 3\n",
    "unknown algo": "seeds: [0]\nentries: [{name: x, algo: dqn}]\n",
    "negative seed": "seeds: [-1]\nentries: [{name: sac}]\n",
    "bad entry name": "seeds: [0]\nentries: [{name: 'a/b'}]\n",
    "repeated entry": "seeds: [0]\nentries: [{name: a}, {name: a}]\n",
    "bad suite": "seeds: [0]\nsuite: holdout\nentries: [{name: a}]\n",
    "bad search range": "seeds: [0]\nentries: [{name: a, search: {n_trials: 2, params: {lr: {low: 1, high: 0}}}}]\n",
}


def _cli(argv: list[str], cwd: Path) -> tuple[int, str]:
    from agents.study import main
    from gc_env.cli import run_cli

    err = io.StringIO()
    old = Path.cwd()
    os.chdir(cwd)
    try:
        code = run_cli(main, argv, prog="python -m agents.study", stderr=err)
    finally:
        os.chdir(old)
    return code, err.getvalue()


def _assert_one_error_line(code: int, err: str) -> None:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m agents.study: error: "), err


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_malformed_spec_is_one_error_line(case: str, tmp_path: Path) -> None:
    (tmp_path / "spec.yml").write_text(BAD_SPECS[case])
    _assert_one_error_line(*_cli(["create", "s", "--spec", "spec.yml"], tmp_path))
    assert not (tmp_path / "runs" / "studies.db").exists()  # refused before the storage is touched


@pytest.mark.parametrize(
    "url",
    [
        "this is not a url",
        "nosuchdb://x/y",
        "postgresql://postgres@127.0.0.1:1/nowhere",  # nothing listens on port 1
        "CORRUPT",
    ],
)
@pytest.mark.parametrize("command", ["create", "work", "status", "report"])
def test_corrupt_or_unreachable_storage_is_one_error_line(url: str, command: str, tmp_path: Path) -> None:
    if url == "CORRUPT":
        (tmp_path / "junk.db").write_bytes(b"this is not a sqlite database, " * 100)
        url = f"sqlite:///{tmp_path / 'junk.db'}"
    (tmp_path / "spec.yml").write_text(yaml.safe_dump(FAKE_SPEC))
    extra = {"create": ["--spec", "spec.yml"], "report": ["--out", "out"]}.get(command, [])
    _assert_one_error_line(*_cli([command, "s", "--storage", url, *extra], tmp_path))


@pytest.mark.parametrize("command", ["work", "status", "report"])
def test_missing_study_is_one_error_line(command: str, tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 's.db'}"
    _new_study(url)
    extra = ["--out", "out"] if command == "report" else []
    code, err = _cli([command, "nosuchstudy", "--storage", url, *extra], tmp_path)
    _assert_one_error_line(code, err)
    assert "no study 'nosuchstudy'" in err


def test_module_entry_point_prints_one_error_line(tmp_path: Path) -> None:
    (tmp_path / "spec.yml").write_text("seeds: [0]\nentries: [{name: a, algo: dqn}]\n")
    proc = subprocess.run(
        [sys.executable, "-m", "agents.study", "create", "s", "--spec", "spec.yml"],
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=WAIT_S,
    )
    _assert_one_error_line(proc.returncode, proc.stderr)
    assert "dqn" in proc.stderr


# --- reliability ------------------------------------------------------------------------------------------------------


def test_killed_worker_loses_nothing(storage_url: str, tmp_path: Path) -> None:
    """SIGKILL a worker mid-trial; another worker fails the stale trial, runs its retry and completes the study:
    every (entry, seed) completes exactly once, and the report counts each once."""
    _kill_mid_trial(storage_url, tmp_path, signal.SIGKILL)


def test_interrupted_worker_puts_its_trial_back(tmp_path: Path) -> None:
    """Ctrl-C (SIGINT): Optuna records the trial FAIL at once (no heartbeat to wait for); the worker has queued a
    copy first, which the next worker completes."""
    _kill_mid_trial(f"sqlite:///{tmp_path / 'runs' / 'studies.db'}", tmp_path, signal.SIGINT)


def _kill_mid_trial(storage_url: str, tmp_path: Path, sig: signal.Signals) -> None:
    name = _new_study(storage_url)
    marks = tmp_path / "marks"
    marks.mkdir()
    doomed = _worker(name, storage_url, marks, STUDY_HANG="1")
    try:
        deadline = time.monotonic() + WAIT_S
        while not any(marks.iterdir()):
            assert doomed.poll() is None, doomed.communicate()[0]
            assert time.monotonic() < deadline, "the worker never started a trial"
            time.sleep(0.05)
        doomed.send_signal(sig)
        doomed.wait(timeout=WAIT_S)
    finally:  # a failed assertion must not leave a hanging worker behind
        if doomed.poll() is None:
            doomed.kill()
            doomed.wait()
    killed_slot = next(marks.iterdir()).stem.replace("_s", "/s")
    if sig == signal.SIGKILL:  # status shows the dead worker's trial, still RUNNING, with its heartbeat
        assert f"{killed_slot} on " in status(name, storage_url) and "last heartbeat" in status(name, storage_url)

    code, out = _finish(_worker(name, storage_url, marks))
    assert code == 0, out
    trials = _trials(name, storage_url)
    assert _complete_slots(trials) == Counter({"alpha/s0": 1, "alpha/s1": 1, "beta/s0": 1, "beta/s1": 1})
    failed = [t for t in trials if t.state.name == "FAIL"]
    assert [t.user_attrs["slot"] for t in failed] == [killed_slot]
    key = "failed_trial" if sig == signal.SIGKILL else "requeued_from"
    retry = [t for t in trials if {**t.system_attrs, **t.user_attrs}.get(key) == failed[0].number]
    assert [t.state.name for t in retry] == ["COMPLETE"] and retry[0].params == failed[0].params
    assert not [t for t in trials if t.state.name in ("RUNNING", "WAITING")]

    final = final_by_slot(trials)
    assert sorted(final) == ["alpha/s0", "alpha/s1", "beta/s0", "beta/s1"]
    assert all(t.state.name == "COMPLETE" for t in final.values())
    report(name, open_storage(storage_url), tmp_path / "report")
    with open(tmp_path / "report" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 5 and Counter(r["state"] for r in rows) == Counter({"COMPLETE": 4, "FAIL": 1})
    text = (tmp_path / "report" / "report.md").read_text()
    # each entry rests on its two seeds, the retried one counted once
    assert "| alpha | sac | 2/2 |" in text and "| beta | td3 | 2/2 |" in text, text
    assert "4 planned trials, 4 complete" in status(name, storage_url)


def test_a_trial_whose_worker_died_before_its_first_heartbeat_is_retried(tmp_path: Path) -> None:
    """A worker killed between taking a trial (RUNNING) and its first heartbeat: Optuna's stale check never sees
    such a trial; the next worker finds it orphaned, fails it and runs its retry."""
    from optuna.trial import TrialState

    url = f"sqlite:///{tmp_path / 'runs' / 'studies.db'}"
    name = _new_study(url)
    storage = open_storage(url)
    study = open_study(name, storage)
    taken = study.get_trials(deepcopy=False)[0]
    trial_id = storage.get_trial_id_from_study_id_trial_number(storage.get_study_id_from_name(name), taken.number)
    assert storage.set_trial_state_values(trial_id, TrialState.RUNNING)  # taken, and its worker gone
    marks = tmp_path / "marks"
    marks.mkdir()
    code, out = _finish(_worker(name, url, marks, STUDY_ORPHAN_AFTER="1"))
    assert code == 0, out
    trials = _trials(name, url)
    assert _complete_slots(trials) == Counter({"alpha/s0": 1, "alpha/s1": 1, "beta/s0": 1, "beta/s1": 1})
    assert [t.number for t in trials if t.state.name == "FAIL"] == [taken.number]


def test_each_queued_trial_goes_to_one_worker(storage_url: str) -> None:
    """Four processes take trials from one queue at once: none is handed out twice.  (On SQLite, Optuna's row lock
    is a no-op: without agents.study's BEGIN IMMEDIATE about one trial in six went to two workers.)"""
    spec = {**FAKE_SPEC, "seeds": list(range(40))}  # 80 queued trials
    name = _new_study(storage_url, spec)
    command = [sys.executable, str(WORKER), "--ask", "20", name, storage_url]
    procs = [subprocess.Popen(command, env=_env(), stdout=subprocess.PIPE, text=True) for _ in range(4)]
    taken = [line for p in procs for line in p.communicate(timeout=WAIT_S)[0].split()]
    assert all(p.returncode == 0 for p in procs)
    assert len(taken) == 80 and len(set(taken)) == 80, Counter(taken).most_common(3)


def test_two_workers_share_a_study(storage_url: str, tmp_path: Path) -> None:
    """Two workers at once on one storage (SQLite file or PostgreSQL): both run trials at the same time (a barrier in
    the fake training), neither fails the other, every trial completes once."""
    name = _new_study(storage_url)
    marks = tmp_path / "marks"
    marks.mkdir()
    workers = [_worker(name, storage_url, marks, STUDY_BARRIER="2") for _ in range(2)]
    results = [_finish(w) for w in workers]
    for code, out in results:
        assert code == 0, out
        assert "0 failed" in out, out
    trials = _trials(name, storage_url)
    assert _complete_slots(trials) == Counter({"alpha/s0": 1, "alpha/s1": 1, "beta/s0": 1, "beta/s1": 1})
    assert not [t for t in trials if t.state.name == "FAIL"]
    assert len({p.suffix for p in marks.iterdir()}) == 2, "both workers ran trials"


def test_a_failing_trial_is_retried_then_recorded_and_the_worker_goes_on(tmp_path: Path) -> None:
    """A training that always raises: its (entry, seed) is tried 1 + MAX_RETRY times, then stays failed; the other
    trials complete; the worker exits 1; status and the report count the failure."""
    url = f"sqlite:///{tmp_path / 's.db'}"
    name = _new_study(url)
    marks = tmp_path / "marks"
    marks.mkdir()
    code, out = _finish(_worker(name, url, marks, STUDY_FAIL="alpha/s1"))
    assert code == 1, out
    trials = _trials(name, url)
    assert _complete_slots(trials) == Counter({"alpha/s0": 1, "beta/s0": 1, "beta/s1": 1})
    failed = [t for t in trials if t.state.name == "FAIL"]
    assert [t.user_attrs["slot"] for t in failed] == ["alpha/s1"] * (1 + MAX_RETRY)
    assert all("fails on purpose" in t.user_attrs["error"] for t in failed)
    text = status(name, url)
    assert "3 complete" in text
    assert [line.split()[4] for line in text.splitlines() if line.startswith("alpha ")] == ["1"]  # the failed column
    report(name, open_storage(url), tmp_path / "report")
    md = (tmp_path / "report" / "report.md").read_text()
    assert "| alpha | sac | 1/2 |" in md  # the failed seed is counted as the worst run, not dropped
    # each failed attempt with its one-line cause, in status and in the report
    causes = [line for line in text.splitlines() if line.startswith("  trial ") and "alpha/s1" in line]
    assert len(causes) == 1 + MAX_RETRY and all("RuntimeError: training alpha/s1 fails on purpose" in c for c in causes)
    assert causes[-1].endswith("(no retry left)")
    assert md.count("alpha/s1: RuntimeError: training alpha/s1 fails on purpose") == 1 + MAX_RETRY


def test_status_and_report_show_why_trials_failed_while_retries_wait(tmp_path: Path) -> None:
    """A worker on a broken machine stops with retries queued: status's failed column says 0 (none is lost yet),
    so the causes are listed beside it, and the report says the planned trials failed, not that they never ran."""
    url = f"sqlite:///{tmp_path / 's.db'}"
    name = _new_study(url)
    marks = tmp_path / "marks"
    marks.mkdir()
    proc = subprocess.run(
        [sys.executable, str(WORKER), name, url, "1"], env={**_env(), "STUDY_MARKS": str(marks), "STUDY_FAIL": "all"},
        capture_output=True, text=True, timeout=WAIT_S,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stdout + proc.stderr
    text = status(name, url)
    causes = [line for line in text.splitlines() if line.startswith("  trial ")]
    assert len(causes) == MAX_FAILURES_IN_A_ROW and all("fails on purpose (a retry is queued)" in c for c in causes), text
    report(name, open_storage(url), tmp_path / "report")
    md = (tmp_path / "report" / "report.md").read_text()
    assert f"{MAX_FAILURES_IN_A_ROW} of them failed and wait for a retry" in md and "## Failed trials" in md


@pytest.mark.parametrize("command", ["work", "status", "report", "ship"])
def test_read_only_commands_create_nothing(command: str, tmp_path: Path) -> None:
    """status, report (and work, ship: they need a study) open an existing storage only: a misspelled study in an
    empty folder, or a misspelled SQLite path, leaves no file, no folder and no database behind."""
    extra = {"report": ["--out", "out"], "ship": ["--as", "a=b", "--dir", "shipped"]}.get(command, [])
    code, err = _cli([command, "typo", *extra], tmp_path)
    _assert_one_error_line(code, err)
    assert "create a study first" in err
    code, err = _cli([command, "typo", "--storage", f"sqlite:///{tmp_path / 'no' / 'such' / 'studies.db'}", *extra], tmp_path)
    _assert_one_error_line(code, err)
    assert list(tmp_path.iterdir()) == []
    empty = tmp_path / "empty.db"  # a SQLite file that is no study storage: no tables appear in it
    import sqlite3

    sqlite3.connect(empty).close()
    code, err = _cli([command, "typo", "--storage", f"sqlite:///{empty}", *extra], tmp_path)
    _assert_one_error_line(code, err)
    assert "holds no study storage" in err and empty.stat().st_size == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.db"]


# --- secrets ----------------------------------------------------------------------------------------------------------

SECRET = "S3CRETpw"
#: URLs with a password that cannot be used: no scheme, a port that is not a number, no database, an unknown
#: scheme, a server that is not there
BAD_SECRET_URLS = {
    "no scheme": (f"alice:{SECRET}@host", "no scheme"),
    "port not a number": (f"postgresql://alice:{SECRET}@host:notaport/db", "port 'notaport'"),
    "no database": (f"postgresql://alice:{SECRET}@host:5432", "names no database"),
    "unknown scheme": (f"nosuchdb://alice:{SECRET}@host/db", "storage nosuchdb://alice:***@host/db"),
    "a password with / and @": ("postgresql://alice:S3C/RET@pw@127.0.0.1:1/db", "alice:***@127.0.0.1:1/db"),
    "unreachable": (f"postgresql://alice:{SECRET}@127.0.0.1:1/db", "storage postgresql://alice:***@127.0.0.1:1/db"),
}


@pytest.mark.parametrize("case", sorted(BAD_SECRET_URLS))
@pytest.mark.parametrize("command", ["create", "work", "status", "report", "ship"])
def test_a_bad_storage_url_is_one_line_without_its_password(case: str, command: str, tmp_path: Path) -> None:
    url, said = BAD_SECRET_URLS[case]
    (tmp_path / "spec.yml").write_text(yaml.safe_dump(FAKE_SPEC))
    extra = {"create": ["--spec", "spec.yml"], "report": ["--out", "out"], "ship": ["--as", "a=b"]}.get(command, [])
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code, err = _cli([command, "s", "--storage", url, *extra], tmp_path)
    _assert_one_error_line(code, err)
    assert said in err, err
    for secret in (SECRET, "S3C/RET@pw", "RET@pw"):
        assert secret not in err + out.getvalue()


def test_no_message_file_or_attribute_holds_the_storage_password(postgres_url: str, tmp_path: Path, caplog) -> None:
    """A real PostgreSQL server (trust authentication: any password is accepted) reached with a URL that carries a
    password: create, work (one trial fails with an error that repeats the URL), status, report and ship print it
    masked, and the storage (trial and study attributes), the files and the logs never hold it."""
    import importlib.util
    import logging

    from agents.study import work

    spec = importlib.util.spec_from_file_location("study_worker", WORKER)
    fake = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("study_worker", fake)  # its dataclass looks its module up
    spec.loader.exec_module(sys.modules["study_worker"])
    fake = sys.modules["study_worker"]
    fake_trainer, fake_evaluate = fake.trainer, fake.evaluate

    url = postgres_url.replace("postgres@", f"postgres:{SECRET}@")
    name = f"t{uuid.uuid4().hex[:10]}"
    (tmp_path / "spec.yml").write_text(yaml.safe_dump({**FAKE_SPEC, "seeds": [0]}))
    marks = tmp_path / "marks"
    marks.mkdir()

    def failing_trainer(job: Any) -> Any:
        if job.slot == "beta/s0":
            raise ConnectionError(f"could not reach {url} (on purpose)")
        return fake_trainer(job)

    printed = io.StringIO()
    caplog.set_level(logging.DEBUG)
    os.environ["STUDY_MARKS"] = str(marks)
    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
            assert _cli(["create", name, "--spec", "spec.yml", "--storage", url], tmp_path)[0] == 0
            counts = work(name, url, heartbeat=1, directory=tmp_path / "study", trainer=failing_trainer,
                          evaluate=fake_evaluate, log=print)  # fmt: skip
            assert counts["complete"] == 1 and counts["failed"] >= 1
            for argv in (["status", name], ["report", name, "--out", "report"]):
                code, err = _cli([*argv, "--storage", url], tmp_path)
                assert code == 0, err
                printed.write(err)
    finally:
        os.environ.pop("STUDY_MARKS", None)
    code, err = _cli(["status", "nosuchstudy", "--storage", url], tmp_path)  # the missing-study message
    assert code == 2 and "no study 'nosuchstudy' in postgresql" in err and "postgres:***@127.0.0.1" in err, err
    printed.write(err)
    text = printed.getvalue()
    assert "postgres:***@127.0.0.1" in text and "could not reach postgresql://postgres:***@" in text
    import sqlalchemy

    engine = open_storage(url).engine  # every row of every table Optuna keeps: studies, trials, their attributes
    with engine.connect() as connection:
        tables = sqlalchemy.inspect(connection).get_table_names()
        stored = "".join(repr(connection.execute(sqlalchemy.text(f'SELECT * FROM "{t}"')).all()) for t in tables)
    assert "could not reach" in stored
    files = "".join(p.read_text(errors="replace") for p in tmp_path.rglob("*") if p.is_file())
    assert "postgres:***@" in files  # the report's command line, masked
    for where in (text, stored, files, caplog.text):
        assert SECRET not in where


def test_a_trial_that_fails_once_is_retried_and_completes(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 's.db'}"
    name = _new_study(url)
    marks = tmp_path / "marks"
    marks.mkdir()
    code, out = _finish(_worker(name, url, marks, STUDY_FAIL_ONCE="beta/s0"))
    assert code == 0, out
    trials = _trials(name, url)
    assert _complete_slots(trials) == Counter({"alpha/s0": 1, "alpha/s1": 1, "beta/s0": 1, "beta/s1": 1})
    assert [t.user_attrs["slot"] for t in trials if t.state.name == "FAIL"] == ["beta/s0"]


def test_a_worker_on_a_broken_machine_stops_instead_of_burning_the_queue(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 's.db'}"
    spec = dict(FAKE_SPEC, seeds=[0, 1, 2, 3])
    name = _new_study(url, spec)
    marks = tmp_path / "marks"
    marks.mkdir()
    e = {"STUDY_MARKS": str(marks)}
    proc = subprocess.run(  # every training raises: an import error on this "machine"
        [sys.executable, str(WORKER), name, url, "1"], env={**_env(), **e, "STUDY_FAIL": "all"},
        capture_output=True, text=True, timeout=WAIT_S,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "worker stops" in proc.stdout
    trials = _trials(name, url)
    assert len([t for t in trials if t.state.name == "FAIL"]) == MAX_FAILURES_IN_A_ROW
    assert len([t for t in trials if t.state.name == "WAITING"]) == 8  # all of them queued again or untouched


def test_a_report_suite_is_scored_apart_and_reported_on_request(tmp_path: Path) -> None:
    """Trials are also scored on the spec's report_suite; report --suite test aggregates those scores, the default
    the choosing suite's; a suite the study was not scored on is refused."""
    url = f"sqlite:///{tmp_path / 's.db'}"
    name = _new_study(url, {**FAKE_SPEC, "report_suite": "test"})
    marks = tmp_path / "marks"
    marks.mkdir()
    code, out = _finish(_worker(name, url, marks))
    assert code == 0, out
    done = [t for t in _trials(name, url) if t.state.name == "COMPLETE"]
    assert all(t.user_attrs["test:metrics"]["acc_reduction"] == pytest.approx(t.user_attrs["acc_reduction"] + 0.2) for t in done)
    report(name, open_storage(url), tmp_path / "chosen")
    report(name, open_storage(url), tmp_path / "reported", suite="test")
    chosen = (tmp_path / "chosen" / "report.md").read_text()
    reported = (tmp_path / "reported" / "report.md").read_text()
    assert "quick suite" in chosen and "test suite" in reported and chosen != reported
    with pytest.raises(ValueError, match="not on 'validation'"):
        report(name, open_storage(url), tmp_path / "x", suite="validation")
    with pytest.raises(ValueError, match="report_suite"):
        parse_spec({**FAKE_SPEC, "report_suite": "quick"})  # the choosing suite itself
    from agents.study import pick

    assert pick(_trials(name, url), "alpha").user_attrs["seed"] == 1  # the choosing suite's best, not the test suite's
    assert pick(_trials(name, url), "nobody") is None


def test_pick_prefers_a_win_with_no_jolt_then_no_jolt_then_the_objective() -> None:
    """Of an entry's runs the choosing suite picks one that beats the paper with no jolt; where none does, one that
    jolts no payload before one that scores higher but jolts."""
    import optuna

    from agents.study import pick

    def run(seed: int, value: float, beats: float, jolts: float) -> optuna.trial.FrozenTrial:
        attrs = {"slot": f"a/s{seed}", "entry": "a", "seed": seed, "beats_paper": beats, "jolts": jolts}
        return optuna.trial.create_trial(value=value, user_attrs=attrs)

    def seed(trials: list) -> int:
        for number, t in enumerate(trials):
            t.number = number
        return pick(trials, "a").user_attrs["seed"]

    assert seed([run(0, 0.70, 0.0, 0.0), run(1, 0.60, 1.0, 0.0), run(2, 0.65, 1.0, 0.0)]) == 2
    assert seed([run(0, 0.61, 0.0, 15.0), run(1, 0.60, 0.0, 0.0)]) == 1
    assert seed([run(0, 0.61, 1.0, 2.0), run(1, 0.50, 0.0, 3.0)]) == 0

    def scored(seed: int, value: float, added_jolts: float, added_failures: float) -> optuna.trial.FrozenTrial:
        attrs = {"slot": f"a/s{seed}", "entry": "a", "seed": seed, "beats_paper": 0.0, "jolts": 3.0,
                 "added_jolts": added_jolts, "added_failures": added_failures}  # fmt: skip
        return optuna.trial.create_trial(value=value, user_attrs=attrs)

    # the corrected rule: jolts the paper's controller shares do not count, an early end it does not have does
    assert seed([scored(0, 0.61, 1.0, 0.0), scored(1, 0.50, 0.0, 0.0)]) == 1
    assert seed([scored(0, 0.61, 0.0, 1.0), scored(1, 0.50, 0.0, 0.0)]) == 1
    assert seed([scored(0, 0.61, 0.0, 0.0), scored(1, 0.65, 0.0, 2.0)]) == 0


def test_a_study_under_way_reports_its_pending_trials_apart(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 's.db'}"
    name = _new_study(url)
    report(name, open_storage(url), tmp_path / "report")
    md = (tmp_path / "report" / "report.md").read_text()
    assert "Partial: 4 planned trials have not completed**" in md


def test_study_and_report_do_not_import_each_other() -> None:
    """agents.study imports agents.study_report; the report and the storage module never import agents.study (the
    one import circle the project had): what both need lives in agents.study_storage and agents.study_spec."""
    import ast

    for name in ("study_report", "study_storage", "study_spec"):
        tree = ast.parse((ROOT / "agents" / f"{name}.py").read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert "agents.study" not in imported, name


# --- one real trial -----------------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_study_shorter_than_one_evaluation_period_runs_to_a_report(tmp_path: Path) -> None:
    """The issue's spec: 1500 env steps (below the default evaluation period), the quick suite and an entry with
    only a name (the recommended configuration, which keeps its best-acc evaluation): the trial evaluates its final
    model at the end, says so, completes, and the study reports."""
    spec = {"timesteps": 1500, "seeds": [0], "suite": "quick", "entries": [{"name": "recommended"}]}
    (tmp_path / "spec.yml").write_text(yaml.safe_dump(spec))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for argv in (["create", "short", "--spec", "spec.yml"], ["work", "short", "--heartbeat", "5"],
                     ["status", "short"], ["report", "short", "--out", "report"]):  # fmt: skip
            code, err = _cli(argv, tmp_path)
            assert code == 0, err
    text = out.getvalue()
    assert "note: no evaluation ran within the 1500 env steps" in text and "1 complete" in text
    (trial,) = _trials("short", f"sqlite:///{tmp_path / 'runs' / 'studies.db'}")
    assert trial.state.name == "COMPLETE" and trial.user_attrs["learning_curve"]["timesteps"] == [1500]
    assert (tmp_path / "report" / "report.md").is_file()


@pytest.mark.slow
def test_smoke_study_trains_saves_scores_and_reports(tmp_path: Path) -> None:
    """The commands end to end (``agents.study.main``, in this process): a 200-step SAC trial scored on the quick
    suite."""
    pytest.importorskip("agents.scoring")
    from agents.pretrained import load_pretrained

    spec = {"timesteps": 200, "seeds": [0], "suite": "quick", "eval_freq": 100, "eval_episodes": 1,
            "entries": [{"name": "sac", "algo": "sac", "hyperparams": {"learning_starts": 50}}]}  # fmt: skip
    (tmp_path / "spec.yml").write_text(yaml.safe_dump(spec))

    def run(*argv: str) -> str:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            code, err = _cli(list(argv), tmp_path)
        assert code == 0, err
        return out.getvalue()

    run("create", "smoke", "--spec", "spec.yml")
    run("work", "smoke", "--heartbeat", "5")
    assert "1 complete" in run("status", "smoke")
    run("report", "smoke", "--out", "report")
    run("ship", "smoke", "--as", "sac=my_sac", "--dir", "shipped")
    shipped = load_pretrained("my_sac", tmp_path / "shipped")
    assert shipped.meta["study"]["seed"] == 0 and "--save-as my_sac" in shipped.meta["command"]
    agent = load_pretrained("sac_s0", tmp_path / "runs" / "studies" / "smoke" / "agents")
    assert agent.meta["timesteps"] == 200
    (trial,) = _trials("smoke", f"sqlite:///{tmp_path / 'runs' / 'studies.db'}")
    assert trial.state.name == "COMPLETE" and trial.user_attrs["entry"] == "sac" and trial.user_attrs["seed"] == 0
    assert "acc_reduction" in trial.user_attrs and trial.user_attrs["learning_curve"]["wall_time_s"]
    assert 0 < trial.user_attrs["paper_peak_vel_error"] < 1 and 0 < trial.user_attrs["paper_peak_pos_error"] < 1
    paper_row = next(line for line in (tmp_path / "report" / "report.md").read_text().splitlines()
                     if line.startswith("| paper's controller | 1 (deterministic)"))  # fmt: skip
    assert f"| {1000 * trial.user_attrs['paper_peak_vel_error']:.0f} |" in paper_row
    for f in ("results.csv", "report.md", "aggregates.png", "performance_profile.png", "learning_curves.png"):
        assert (tmp_path / "report" / f).is_file()


def test_a_short_heartbeat_does_not_fail_the_trials_of_a_slower_one(tmp_path: Path) -> None:
    """The grace period is each worker's setting: a worker beating every second must not judge the trial of a live
    worker beating every 30 s as stale after 2 s."""
    url = f"sqlite:///{tmp_path / 'runs' / 'studies.db'}"
    name = _new_study(url)
    marks = tmp_path / "marks"
    marks.mkdir()
    slow = _worker(name, url, marks, heartbeat=30, STUDY_HANG="1")
    fast = None
    try:
        deadline = time.monotonic() + WAIT_S
        while not any(marks.iterdir()):
            assert slow.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        fast = _worker(name, url, marks, heartbeat=1)
        while len(_complete_slots(_trials(name, url))) < 3:  # the fast worker ran the other three trials
            assert fast.poll() is None and time.monotonic() < deadline, fast.communicate()[0]
            time.sleep(0.1)
        time.sleep(4)  # the fast worker waits for the slow one's trial, looking for stale trials every second
        running = [t for t in _trials(name, url) if t.state.name == "RUNNING"]
        assert len(running) == 1 and not [t for t in _trials(name, url) if t.state.name == "FAIL"]
    finally:
        for proc in (slow, fast):
            if proc is not None:
                proc.kill()
                proc.wait(timeout=WAIT_S)


def test_the_group_table_splits_the_cases_by_group_and_shows_random_motion_as_error_over_passive() -> None:
    import numpy as np

    from agents.study_report import EntryScores, _group_table

    acc_cases = ["nominal | step +1.03 N", "held-out #1 | step -1.03 N", "nominal | random motion 1"]
    es = EntryScores("x", "sac", ["x/s0", "x/s1"], 2)
    es.tasks = {"acc_reduction": np.array([[0.8, 0.8, 0.6], [0.8, 0.8, 0.6]]), "friction_reduction": np.array([[0.9], [0.9]])}
    es.cases = {"acc_reduction": acc_cases, "friction_reduction": ["nominal | ramp +0.25 N/s"]}
    es.metrics = [
        {"peak_vel_error": 0.1, "peak_pos_error": 0.05, "jolts": 1},
        {"peak_vel_error": 0.3, "peak_pos_error": 0.07, "jolts": 0},
    ]
    paper = {"acc_reduction": np.array([[0.7, 0.7, 0.5]]), "friction_reduction": np.array([[0.8]])}
    lines = _group_table({"x": es}, paper)
    assert lines[2] == "| paper's controller | 1 (deterministic) | 70.0% | 0.500 | 80.0% |  |  | |"  # no paper peaks stored
    for m in es.metrics:  # trials scored since they were: the paper's largest peaks over the same cases
        m.update(paper_peak_vel_error=0.12, paper_peak_pos_error=0.075)
    lines = _group_table({"x": es}, paper)
    assert lines[2] == "| paper's controller | 1 (deterministic) | 70.0% | 0.500 | 80.0% | 120 | 75 | |"
    expected = "| x | 2/2 | 80.0% [80.0, 80.0] | 0.400 [0.400, 0.400] | 90.0% [90.0, 90.0] | 200 (100-300) | 60 (50-70) | 1 |"
    assert lines[3] == expected


def test_the_learning_curve_figure_shows_its_whole_y_label() -> None:
    """The y-axis label of learning_curves.png lies inside the figure (it was cut off at the top)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agents.study_report import EntryScores, learning_curve_figure

    curve = {"timesteps": [7000, 14000, 21000, 28000], "mean_reward": [-350.0, -340.0, -330.0, -320.0],
             "wall_time_s": [25.0, 50.0, 75.0, 100.0]}  # fmt: skip
    scores = {"sac": EntryScores("sac", "sac", ["sac/s0", "sac/s1"], 2, curves=[curve, curve])}
    fig = learning_curve_figure(scores, {"sac": "C0"})
    fig.set_dpi(120)  # as the report saves it
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    box = ax.yaxis.label.get_window_extent(renderer)
    assert fig.bbox.y0 <= box.y0 and box.y1 <= fig.bbox.y1 and fig.bbox.x0 <= box.x0
    assert box.height <= ax.get_window_extent(renderer).height  # no taller than its axes: nothing reaches the edge
    plt.close(fig)


@pytest.mark.parametrize(
    ("url", "shown"),
    [
        ("postgresql://alice:S3CRETpw@host:5432/db", "postgresql://alice:***@host:5432/db"),
        ("alice:S3CRETpw@host", "alice:***@host"),  # no scheme: not parsable, masked all the same
        ("postgresql://alice:S3CRETpw@host:notaport/db", "postgresql://alice:***@host:notaport/db"),
        ("postgresql://alice:S3C@RET:pw@host/db", "postgresql://alice:***@host/db"),  # an @ and a : in the password
        ("postgresql://alice@host/db", "postgresql://alice@host/db"),  # no password: nothing to mask
        ("sqlite:///runs/studies.db", "sqlite:///runs/studies.db"),
    ],
)
def test_display_url_masks_the_password_parsable_or_not(url: str, shown: str) -> None:
    from agents.study_storage import display_url, scrub

    assert display_url(url) == shown
    for secret in ("S3CRETpw", "S3C@RET:pw"):
        if secret in url:  # a database error that repeats the URL, or the password alone
            assert secret not in scrub(f"error at {url}: password {secret!r} refused", url)


@pytest.mark.parametrize(
    ("url", "said"),
    [
        ("alice:S3CRETpw@host", "has no scheme"),
        ("postgresql://alice:S3CRETpw@host:notaport/db", "the port 'notaport' after the host is not a number"),
        ("postgresql://alice:S3CRETpw@host", "names no database"),
        ("://alice:S3CRETpw@host/db", "is not a scheme"),
    ],
)
def test_a_url_that_is_not_one_says_what_is_wrong(url: str, said: str) -> None:
    from agents.study_storage import check_url

    with pytest.raises(ValueError, match=said) as err:
        check_url(url)
    assert "S3CRET" not in str(err.value)
    for fine in ("sqlite:///x.db", "postgresql://u:p@[::1]:5432/db", "postgresql:///db", "mysql+pymysql://u:p@h/db"):
        check_url(fine)


def test_a_spec_may_ask_for_the_robustness_sweep_of_every_trial() -> None:
    from agents.study_spec import parse_spec

    base = {"seeds": [0], "entries": [{"name": "a", "algo": "sac"}]}
    assert parse_spec(base).robustness is False
    spec = parse_spec({**base, "robustness": True})
    assert spec.robustness and parse_spec(spec.to_dict()) == spec
    with pytest.raises(ValueError, match="robustness"):
        parse_spec({**base, "robustness": "yes"})


def test_the_report_gives_each_entrys_robustness_over_its_seeds() -> None:
    from types import SimpleNamespace

    from agents.study_report import robustness_lines

    def trial(entry: str, seed: int, scores: dict[str, float]) -> SimpleNamespace:
        return SimpleNamespace(user_attrs={"entry": entry, "seed": seed, "robustness": scores},
                               state=SimpleNamespace(name="COMPLETE"), value=0.5)  # fmt: skip

    final = {"a/s0": trial("a", 0, {"x": 0.5, "y": 1.0}), "a/s1": trial("a", 1, {"x": 1.0, "y": 1.0})}
    text = "\n".join(robustness_lines(final))
    assert "| a | 2 | 0.75 [0.50, 1.00] | 1.00 [1.00, 1.00] | 0.88 |" in text
    assert robustness_lines({}) == []


def test_a_trials_agent_is_swept_by_the_workers_function() -> None:
    """agents.scoring.agent_scores on an agent in the study's form (make_env and predict): one score an axis."""
    import baselines
    from agents.scoring import LiveAgent, agent_scores
    from gc_env import PlantParams
    from gc_env.protocol import robustness

    agent = LiveAgent(baselines.PaperController(PlantParams()), "gc_env/GravityCompensation-v0", {})
    axes = robustness.parse_axes(["sensing_delay=0,3"])
    scores = agent_scores(agent, axes=axes, rigs=1)
    assert [s["axis"] for s in scores] == ["sensing_delay"] and 0.0 <= scores[0]["score"] <= 1.0
    # the validation draw (for choosing) is other rigs than the test draw (for reporting)
    drawn = {d: robustness.build_cases(axes, 1, robustness.sweep_seed(d))[0].true_params for d in ("validation", "test")}
    assert drawn["validation"] != drawn["test"]
    assert drawn["test"] == robustness.build_cases(axes, 1)[0].true_params  # the sweep's default draw: test
    with pytest.raises(ValueError, match="validation"):
        agent_scores(agent, axes=axes, rigs=1, suite="quick")


def test_the_robust_ladder_adds_one_technique_a_rung_at_one_budget() -> None:
    from agents.config import DEFAULT_ENV_KWARGS

    spec = load_spec(ROOT / "agents" / "studies" / "robust.yml")
    names = ["recommended", "shield", "zero_start", "departures", "memory", "smooth"]
    assert [e.name for e in spec.entries] == [*names, "smooth_damped_robust", "smooth_state_robust"]
    assert spec.robustness and len(spec.seeds) == 5 and spec.suite == "validation" and spec.timesteps == 28000
    assert spec.entries[0].env_kwargs == DEFAULT_ENV_KWARGS and not spec.entries[0].hyperparams
    added = []
    ladder = spec.entries[: len(names)]
    for before, after in itertools.pairwise(ladder):
        assert after.algo == before.algo == "sac"
        env = {k: v for k, v in after.env_kwargs.items() if before.env_kwargs.get(k) != v}
        hyper = {k: v for k, v in (after.hyperparams or {}).items() if (before.hyperparams or {}).get(k) != v}
        assert set(before.env_kwargs) <= set(after.env_kwargs)
        assert set(before.hyperparams or {}) <= set(after.hyperparams or {})
        added.append(sorted(env) + sorted(hyper))
    assert added == [["gate_reference", "shield"], ["zero_start"], ["departures"], ["action_history", "history"],
                     ["caps_sigma", "caps_spatial", "caps_temporal"]]  # fmt: skip
    # the last rung again on each robust base: the base is chosen on validation too
    for entry, base in zip(spec.entries[len(names) :], ("pi_fuzzy_damped_robust", "pi_fuzzy_state_robust"), strict=True):
        assert entry.env_kwargs == {**ladder[-1].env_kwargs, "base": base} and entry.hyperparams == ladder[-1].hyperparams
    assert parse_spec(spec.to_dict()) == spec


def test_a_spec_may_ask_for_the_joint_draw_of_every_trial() -> None:
    from agents.study_spec import parse_spec

    base = {"seeds": [0], "entries": [{"name": "a", "algo": "sac"}]}
    assert parse_spec(base).joint == 0
    spec = parse_spec({**base, "joint": 20})
    assert spec.joint == 20 and parse_spec(spec.to_dict()) == spec
    for bad in (True, -1, 2.5, 501):
        with pytest.raises(ValueError, match="joint"):
            parse_spec({**base, "joint": bad})


def test_the_paper_on_the_joint_draw_is_scored_as_the_paper_beside_itself() -> None:
    """agents.scoring.agent_joint on the paper's controller in the study's agent form: its figures are the
    paper's own on the same rigs, and the report counts such a run as not holding up (no larger step reduction)."""
    from types import SimpleNamespace

    import baselines
    from agents.scoring import LiveAgent, agent_joint
    from agents.study_report import joint_lines
    from gc_env import PlantParams

    agent = LiveAgent(baselines.PaperController(PlantParams()), "gc_env/GravityCompensation-v0", {})
    scores = agent_joint(agent, 2)
    for key in ("failures", "jolts", "rest_motion", "step_reduction", "friction_reduction"):
        assert scores[key] == scores[f"paper_{key}"], key
    trial = SimpleNamespace(user_attrs={"entry": "a", "seed": 0, "joint": scores}, state=SimpleNamespace(name="COMPLETE"),
                            value=0.5)  # fmt: skip
    text = "\n".join(joint_lines({"a/s0": trial}))
    assert "| a | 1 |" in text and text.rstrip().endswith("| 0 of 1 |")
    assert joint_lines({}) == []
