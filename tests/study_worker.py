"""A study worker whose training and evaluation are fakes, for the engine's reliability tests (tests/test_study.py):

    python tests/study_worker.py NAME STORAGE_URL HEARTBEAT_S
    python tests/study_worker.py --ask N NAME STORAGE_URL

It runs the real ``agents.study.work`` loop.  Environment:

- ``STUDY_MARKS``: a folder; each trial writes ``<slot>.<pid>`` there when it starts;
- ``STUDY_HANG=1``: each trial then blocks (the test kills the worker with SIGKILL);
- ``STUDY_BARRIER=N``: each trial waits until trials of N different workers have started (so the workers provably
  run trials at the same time);
- ``STUDY_FAIL=<slot>``: that slot's training raises (``all``: every training);
- ``STUDY_FAIL_ONCE=<slot>``: that slot's first training raises, its next ones succeed;
- ``STUDY_ORPHAN_AFTER=S``: a RUNNING trial that never started counts as orphaned after S seconds.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from agents.study import Evaluation, TrainedAgent, TrialJob, work


@dataclass
class FakeAgent:
    seed: int


def trainer(job: TrialJob) -> TrainedAgent:
    marks = Path(os.environ["STUDY_MARKS"])
    (marks / f"{job.agent_name}.{os.getpid()}").touch()
    if os.environ.get("STUDY_HANG"):
        while True:
            time.sleep(0.05)
    barrier = int(os.environ.get("STUDY_BARRIER", "0"))
    deadline = time.monotonic() + 120
    while len({p.suffix for p in marks.iterdir() if p.suffix}) < barrier:
        if time.monotonic() > deadline:
            raise RuntimeError(f"the other workers never started a trial ({sorted(p.name for p in marks.iterdir())})")
        time.sleep(0.05)
    if os.environ.get("STUDY_FAIL") in (job.slot, "all"):
        raise RuntimeError(f"training {job.slot} fails on purpose")
    if os.environ.get("STUDY_FAIL_ONCE") == job.slot and not (marks / "failed-once").exists():
        (marks / "failed-once").touch()
        raise RuntimeError(f"training {job.slot} fails once on purpose")
    curve = {"timesteps": [100, 200, 300], "mean_reward": [-3.0, -2.0, -1.0 + 0.1 * job.seed], "wall_time_s": [1.0, 2.0, 3.0]}
    return TrainedAgent(FakeAgent(job.seed), job.agent_name, learning_curve=curve, wall_time_s=3.0)


def evaluate(agent: FakeAgent, suite: str) -> Evaluation:
    metrics = {
        "acc_reduction": 0.6 + 0.01 * agent.seed + (0.2 if suite == "test" else 0.0),  # tells the suites apart
        "acc_vs_paper": -0.1 + 0.05 * agent.seed,
        "friction_vs_paper": -0.002,
        "jolts": 0.0,
        "beats_paper": 1.0,
    }
    cases = {f"nominal | step {k}": {"acc_reduction": 0.6 + 0.01 * (agent.seed + k)} for k in range(3)}
    cases["nominal | ramp"] = {"friction_reduction": 0.95}
    paper = {f"nominal | step {k}": {"acc_reduction": 0.6} for k in range(3)}
    paper["nominal | ramp"] = {"friction_reduction": 0.93}
    return Evaluation(metrics, cases, paper)


def ask(name: str, url: str, n: int) -> None:
    """``python tests/study_worker.py --ask N NAME URL``: take N trials from the queue as fast as possible (Optuna's
    ``Study.ask``), print the ``slot`` of each."""
    import optuna

    from agents.study import open_storage

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.load_study(study_name=name, storage=open_storage(url))
    for _ in range(n):
        print(study.ask().user_attrs.get("slot"))


if __name__ == "__main__":
    # a process started from a background job inherits SIGINT ignored (POSIX), and Python then leaves it ignored:
    # the interrupted-worker test sends SIGINT and needs Python's KeyboardInterrupt whatever started the tests
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if sys.argv[1] == "--ask":
        ask(sys.argv[3], sys.argv[4], int(sys.argv[2]))
        sys.exit(0)
    name, url, heartbeat = sys.argv[1], sys.argv[2], int(sys.argv[3])
    orphan = os.environ.get("STUDY_ORPHAN_AFTER")
    orphan_after_s = None if orphan is None else float(orphan)
    counts = work(name, url, heartbeat=heartbeat, trainer=trainer, evaluate=evaluate, orphan_after_s=orphan_after_s)
    sys.exit(1 if counts["stopped"] or counts["missing"] else 0)
