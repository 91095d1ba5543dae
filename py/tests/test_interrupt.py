"""Ctrl-C stops long calls: a SIGINT to a Python process in the middle of a sweep or a
run raises KeyboardInterrupt there within a moment, and a resumed sweep finishes."""

import signal
import subprocess
import sys
import textwrap
import time

import sans
from conftest import ROOT

LONG_SWEEP = textwrap.dedent(
    """
    import sys, sans
    print("started", flush=True)
    try:
        sans.sweep("scenarios/avoid.toml", replicas=2000, out=sys.argv[1])
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        raise SystemExit(130)
    print("finished", flush=True)
    """
)

LONG_RUN = textwrap.dedent(
    """
    import sans
    s = sans.Scenario.load("scenarios/max_complex.toml").replace(duration_s=1e6)
    print("started", flush=True)
    try:
        sans.run(s, every=100000)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        raise SystemExit(130)
    """
)


def interrupt(script: str, *args: str, journal=None) -> tuple[subprocess.CompletedProcess, float]:
    """Starts `script`, waits until it is under way (rows in `journal`, when given),
    sends SIGINT; returns how it ended and how long after the signal."""
    p = subprocess.Popen(
        [sys.executable, "-c", script, *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert p.stdout.readline().strip() == "started"
    deadline = time.perf_counter() + 120
    while journal is not None and time.perf_counter() < deadline and p.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 2:
            break
        time.sleep(0.1)
    time.sleep(1.0)
    assert p.poll() is None, "it finished before the signal"
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err), time.perf_counter() - sent


def test_sigint_stops_a_long_sweep_keeping_whole_rows(tmp_path):
    done, waited = interrupt(LONG_SWEEP, str(tmp_path), journal=tmp_path / "runs.journal.csv")
    assert done.returncode == 130, done.stderr
    assert "interrupted" in done.stdout
    assert waited < 10
    journal = (tmp_path / "runs.journal.csv").read_text().splitlines()
    assert 0 < len(journal) < 30_000
    assert not (tmp_path / "runs.csv").exists()
    # Every journalled row is whole (the journal is what `resume` carries on from).
    assert all(line.count(",") >= 18 for line in journal)


def test_sigint_stops_a_long_run():
    done, waited = interrupt(LONG_RUN)
    assert done.returncode == 130, done.stderr
    assert "interrupted" in done.stdout
    assert waited < 10


def test_resume_carries_on_from_an_interrupted_sweep(tmp_path):
    # 600 runs of 6,000 steps on one job: seconds of work, so the signal lands mid-way.
    script = LONG_SWEEP.replace("replicas=2000", "replicas=40, set={'duration_s': 60.0}, jobs=1")
    script = script.replace("out=sys.argv[1])", "out=sys.argv[1], resume=True)")
    first, _ = interrupt(script, str(tmp_path), journal=tmp_path / "runs.journal.csv")
    assert first.returncode == 130, first.stderr
    kept = len((tmp_path / "runs.journal.csv").read_text().splitlines())
    assert 0 < kept < 600
    rows = sans.sweep("scenarios/avoid.toml", replicas=40, set={"duration_s": 60.0}, out=tmp_path, resume=True)
    assert len(rows) == 600 and (rows["status"] == "ok").all()
