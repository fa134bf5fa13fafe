"""Interrupted work is kept and resumed: evaluate's runs stream to a partial file (a real
SIGINT to a real `quadstep evaluate`), SIGTERM leaves no worker behind, and collect
resumes only episodes of the same protocol."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

import quadstep
from quadstep.cli import main
from quadstep.errors import UsageError
from quadstep.evaluation.result_stream import ResultStream

SOURCE = os.path.dirname(os.path.dirname(os.path.abspath(quadstep.__file__)))
# Three blind runs of about a second each (on one worker): long enough to interrupt
# between the first and the last.
SHORT_SCENARIO = "short:\n  time_limit: 2.0\n"
# Runs far longer than the test waits: a worker that outlived its parent would be seen.
LONG_SCENARIO = ("long:\n  time_limit: 60.0\n  goal: {x: 30.0, y: 0.0}\n"
                 "  terrain: {length: 40.0}\n")
WALL_CLOCK_FIELDS = ("wall_time_s", "realtime_factor", "realtime_factor_cpu", "planning_time_ms")


def _evaluate(tmp_path, scenario, json_name):
    return [sys.executable, "-m", "quadstep", "evaluate", "--scenario-file",
            str(tmp_path / f"{scenario}.yaml"), "--scenario", scenario, "--planner", "blind",
            "--attempts", "3", "--workers", "1", "--json", str(tmp_path / json_name)]


def _start(command, cwd):
    # SIGINT at its default, whatever the shell that runs the tests left it at (a
    # background job's is ignored), so that Python turns it into KeyboardInterrupt.
    return subprocess.Popen(command, cwd=cwd, env=dict(os.environ, PYTHONPATH=SOURCE),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(condition, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def _streamed_runs(path):
    if not os.path.exists(path):
        return 0
    with open(path) as f:
        return sum(1 for line in f if line.startswith('{"job"'))


def _comparable(runs):
    return [{k: v for k, v in run.items() if k not in WALL_CLOCK_FIELDS} for run in runs]


def test_an_interrupted_evaluate_keeps_its_runs_and_a_rerun_resumes(tmp_path):
    (tmp_path / "short.yaml").write_text(SHORT_SCENARIO)
    partial = tmp_path / "e.partial.jsonl"
    process = _start(_evaluate(tmp_path, "short", "e.json"), tmp_path)
    _wait_for(lambda: _streamed_runs(partial) >= 1 or process.poll() is not None, 120,
              "the first finished run")
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGINT, err
    assert "Traceback" not in err
    kept = _streamed_runs(partial)
    assert 1 <= kept < 3, "the signal came after the last run"
    assert f"{kept} finished run" in err and str(partial) in err
    assert not (tmp_path / "e.json").exists()

    resumed = subprocess.run(_evaluate(tmp_path, "short", "e.json"), cwd=tmp_path,
                             env=dict(os.environ, PYTHONPATH=SOURCE), capture_output=True,
                             text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{kept} of 3 runs already done, {3 - kept} to run" in resumed.stdout
    assert not partial.exists()  # the JSON holds everything now
    runs = json.loads((tmp_path / "e.json").read_text())["runs"]
    assert [run["seed"] for run in runs] == [0, 1, 2]

    fresh = subprocess.run(_evaluate(tmp_path, "short", "fresh.json"), cwd=tmp_path,
                           env=dict(os.environ, PYTHONPATH=SOURCE), capture_output=True,
                           text=True, timeout=120)
    assert fresh.returncode == 0, fresh.stderr
    assert _comparable(runs) == _comparable(json.loads((tmp_path / "fresh.json").read_text())["runs"])


def _descendants(pid):
    """The processes below `pid` (from /proc), alive (zombies do not count)."""
    children = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":
            children.setdefault(int(fields[1]), []).append(int(entry))
    found, stack = [], [pid]
    while stack:
        for child in children.get(stack.pop(), []):
            found.append(child)
            stack.append(child)
    return found


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc to find the workers")
def test_sigterm_ends_evaluate_and_its_workers(tmp_path):
    (tmp_path / "long.yaml").write_text(LONG_SCENARIO)
    process = _start(_evaluate(tmp_path, "long", "e.json"), tmp_path)
    workers = []

    def pool_started():
        workers[:] = _descendants(process.pid)
        return any(b"spawn_main" in open(f"/proc/{pid}/cmdline", "rb").read()
                   for pid in workers if _alive(pid))
    _wait_for(pool_started, 120, "the pool's worker")
    time.sleep(1.0)  # the worker is inside its run
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGTERM, err
    assert "interrupted (SIGTERM)" in err and "Traceback" not in err
    # A worker left running would go on with its minute-long run.
    _wait_for(lambda: not any(_alive(pid) for pid in workers), 5, "the workers to end")


def test_collect_refuses_to_resume_another_protocol(tmp_path, capsys):
    out = tmp_path / "ds"
    collect = ["collect", "--out", str(out), "--workers", "1", "--steady-hold", "0.3"]
    assert main(collect + ["--limit", "1"]) == 0
    parts = tmp_path / "ds.parts"
    recorded = json.loads((parts / "protocol.json").read_text())
    assert recorded["steady_hold_s"] == 0.3 and recorded["seed"] == 0
    meta = (out / "meta.json").read_text()
    capsys.readouterr()

    assert main(collect[:-1] + ["0.4", "--seed", "7", "--limit", "1", "--force"]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1
    assert "--steady-hold 0.3 there, 0.4 now" in error and "--seed 0 there, 7 now" in error
    assert (out / "meta.json").read_text() == meta  # nothing rewritten
    assert sorted(os.listdir(parts)) == ["protocol.json", "steady_000.npz"]

    # The same protocol resumes (and --force replaces the finished dataset).
    assert main(collect + ["--limit", "2", "--force"]) == 0
    assert "2 episodes, 1 already done" in capsys.readouterr().out
    protocol = json.loads((out / "meta.json").read_text())["source"]["protocol"]
    assert protocol["steady_hold_s"] == 0.3 and protocol["episodes"] == 2


def test_collect_refuses_parts_without_a_protocol(tmp_path, capsys):
    parts = tmp_path / "ds.parts"
    parts.mkdir()
    (parts / "steady_000.npz").write_bytes(b"")
    assert main(["collect", "--out", str(tmp_path / "ds"), "--workers", "1", "--limit", "1"]) == 2
    assert "no record of their protocol" in capsys.readouterr().err


def test_a_stream_drops_a_cut_line_and_refuses_another_context(tmp_path):
    path = str(tmp_path / "e.partial.jsonl")
    stream = ResultStream(path, "evaluate", {"scenario file": "a"})
    assert stream.open() == {}
    stream.add("job0", {"seed": 0})
    stream.add("job1", {"seed": 1})
    stream.close()
    with open(path, "a") as f:
        f.write('{"job": "job2", "rec')  # a crash in the middle of a line
    again = ResultStream(path, "evaluate", {"scenario file": "a"})
    assert again.open() == {"job0": {"seed": 0}, "job1": {"seed": 1}}
    again.close()
    with pytest.raises(UsageError, match="another scenario file"):
        ResultStream(path, "evaluate", {"scenario file": "b"}).open()
    with pytest.raises(UsageError, match="quadstep evaluate"):
        ResultStream(path, "benchmark", {"scenario file": "a"}).open()


def test_collect_runs_a_scenario_files_controller_and_keeps_it_apart(tmp_path, capsys):
    # `collect --scenario-file` (e.g. `quadstep calibrate`'s output) runs that scenario's
    # controller: the dataset records it, and parts of it are not resumed by the defaults.
    scenario = tmp_path / "twin.yaml"
    scenario.write_text("calibrated:\n  controller: {swing_duration_s: 0.26}\n")
    out = tmp_path / "ds"
    collect = ["collect", "--out", str(out), "--workers", "1", "--steady-hold", "0.3",
               "--limit", "1"]
    assert main(collect + ["--scenario-file", str(scenario)]) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert meta["controller"]["config"]["swing_duration_s"] == 0.26
    capsys.readouterr()
    assert main(collect + ["--force"]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "swing_duration_s" in error
    assert main(collect + ["--scenario", "calibrated"]) == 2
    assert "--scenario needs --scenario-file" in capsys.readouterr().err


def test_a_signal_that_another_thread_receives_waits_until_the_record_is_kept(tmp_path,
                                                                            monkeypatch):
    # A Ctrl-C that lands while a record is being written, delivered to another thread of
    # the process (as Dask's and tqdm's threads receive it), interrupts only after both the
    # file and the count have the record: the count that an interrupted sweep reports is
    # what the file holds.
    import threading

    stream = ResultStream(str(tmp_path / "s.partial.jsonl"), "test", {})
    stream.open()
    real_fsync = os.fsync
    # A thread that exists before the write (as the cluster's do), so that it does not
    # inherit a signal mask set for the write, and that sends the signal mid-write.
    go, sent = threading.Event(), threading.Event()

    def send():
        go.wait()
        os.kill(os.getpid(), signal.SIGINT)
        sent.set()

    sender = threading.Thread(target=send, daemon=True)
    sender.start()

    def fsync_then_signal(fd):
        real_fsync(fd)
        go.set()
        sent.wait(5.0)
        time.sleep(0.05)          # the main thread passes bytecode boundaries meanwhile

    monkeypatch.setattr(os, "fsync", fsync_then_signal)
    # Ctrl-C's own handler, whatever an earlier test of this process left installed.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            stream.add("a", {"x": 1})
        assert sent.is_set()                  # the signal came during the write
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler   # restored
    finally:
        signal.signal(signal.SIGINT, previous)
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert len(stream) == 1 and _streamed_runs(stream.path) == 1
    stream.close()
