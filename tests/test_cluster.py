"""Sweeps on Dask clusters (evaluation/cluster.py): a worker killed mid-sweep loses no run,
and a sweep gives the same records on the embedded cluster, on a cluster given by
--scheduler or QUADSTEP_SCHEDULER, and on `dask scheduler` / `dask worker` processes."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

import quadstep
from quadstep.cli import main
from quadstep.evaluation.cli import RunSweep
from quadstep.evaluation.cluster import (ALLOWED_FAILURES, SCHEDULER_ENV, ClusterOptions,
                                         FinishedResults, LocalSweepCluster, is_crashed)
from quadstep.evaluation.result_stream import ResultStream

SOURCE = os.path.dirname(os.path.dirname(os.path.abspath(quadstep.__file__)))
# Two A* runs of about a second each: the flat walkway, its goal near.
NEAR_SCENARIO = "near:\n  goal: {x: 0.8, y: 0.0}\n  time_limit: 8.0\n"
WALL_CLOCK_FIELDS = ("wall_time_s", "realtime_factor", "realtime_factor_cpu", "planning_time_ms")


@pytest.fixture(scope="module")
def cluster():
    """One embedded-style cluster for the module: 2 worker processes of 1 thread."""
    dut = LocalSweepCluster(2)
    yield dut
    dut.close()


def _tiny_job(job, marker_folder):
    """A stand-in for a run: job ("dies once", k) kills its worker the first time it runs,
    job ("dies always", k) every time, the others sleep a little."""
    kind, seed = job
    marker = os.path.join(marker_folder, f"{kind}-{seed}")
    if kind == "dies always" or (kind == "dies once" and not os.path.exists(marker)):
        open(marker, "a").close()
        os.kill(os.getpid(), signal.SIGKILL)  # as the kernel's OOM killer does
    time.sleep(0.2)
    return {"seed": seed, "success": True, "reason": "done"}


def _crashed_record(job, reason):
    return {"seed": job[1], "success": False, "reason": reason}


def test_a_worker_killed_mid_sweep_loses_no_run(cluster, tmp_path):
    jobs = [("runs", 0), ("runs", 1), ("dies once", 2), ("runs", 3), ("dies always", 4),
            ("runs", 5)]
    stream = ResultStream(str(tmp_path / "s.partial.jsonl"), "test", {})
    records = list(RunSweep(_tiny_job, jobs, ClusterOptions(scheduler=cluster.scheduler_address),
                            stream, inputs=lambda job: (str(tmp_path),),
                            crashed=_crashed_record))
    assert [r["seed"] for r in records] == [0, 1, 2, 3, 4, 5]
    # The run whose worker was killed once ran again on a worker and finished.
    assert [r["success"] for r in records] == [True, True, True, True, False, True]
    crashed = records[4]
    assert is_crashed(crashed)
    assert f"died {ALLOWED_FAILURES + 1} times" in crashed["reason"]
    # Every record, the crashed one too, was streamed as it came.
    again = ResultStream(stream.path, "test", {})
    assert len(again.open()) == 6
    again.close()
    # The cluster replaces its killed workers.
    from distributed import Client
    with Client(cluster) as client:
        client.wait_for_workers(2, timeout=60)


def _evaluate(tmp_path, json_name, *flags):
    scenario_file = tmp_path / "near.yaml"
    scenario_file.write_text(NEAR_SCENARIO)
    path = tmp_path / json_name
    assert main(["evaluate", "--scenario-file", str(scenario_file), "--scenario", "near",
                 "--horizons", "3", "--attempts", "2", "--json", str(path), *flags]) == 0
    return json.loads(path.read_text())["runs"]


def _comparable(runs):
    """The records apart from their wall-clock fields, as JSON text (NaN equals NaN)."""
    return [json.dumps({k: v for k, v in run.items() if k not in WALL_CLOCK_FIELDS},
                       sort_keys=True) for run in runs]


@pytest.fixture(scope="module")
def embedded_runs(tmp_path_factory):
    """The near sweep on an embedded cluster of 2 workers (the default way)."""
    return _evaluate(tmp_path_factory.mktemp("embedded"), "embedded.json", "--workers", "2")


def test_evaluate_gives_the_same_records_on_a_cluster_given_by_address(
        cluster, embedded_runs, tmp_path, monkeypatch, capsys):
    assert [(r["seed"], r["success"]) for r in embedded_runs] == [(0, True), (1, True)]
    by_flag = _evaluate(tmp_path, "flag.json", "--scheduler", cluster.scheduler_address)
    monkeypatch.setenv(SCHEDULER_ENV, cluster.scheduler_address)
    by_environment = _evaluate(tmp_path, "environment.json")
    assert f"the Dask cluster at {cluster.scheduler_address}" in capsys.readouterr().err
    assert _comparable(by_flag) == _comparable(embedded_runs)
    assert _comparable(by_environment) == _comparable(embedded_runs)


def test_evaluate_refuses_workers_with_scheduler_and_a_scheduler_nobody_runs(tmp_path, capsys):
    assert main(["evaluate", "--scenario", "flat", "--workers", "2", "--scheduler",
                 "tcp://127.0.0.1:9"]) == 2
    assert "--workers sizes the embedded cluster" in capsys.readouterr().err
    assert main(["evaluate", "--scenario", "flat", "--scheduler",
                 str(tmp_path / "missing.json")]) == 2
    assert "no such scheduler file" in capsys.readouterr().err


def test_a_missing_scheduler_file_is_refused_before_any_output(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)          # where collect's default output folder would be made
    missing = str(tmp_path / "missing.json")
    for argv in (["evaluate", "--scenario", "flat", "--json", "runs/e.json"],
                 ["benchmark", "--terrains", "1", "--json", "runs/b.json", "--dump", "runs/d"],
                 ["collect", "--limit", "1"]):
        os.makedirs("runs", exist_ok=True)
        assert main(argv + ["--scheduler", missing]) == 2, argv
        error = capsys.readouterr().err.strip()
        assert len(error.splitlines()) == 1 and "no such scheduler file" in error
        assert os.listdir("runs") == [], argv      # no partial file, no dumped terrain
        assert not os.path.exists("out"), argv     # no default folder


def test_a_sweep_writes_its_stream_only_once_the_cluster_answers(tmp_path, monkeypatch):
    import contextlib

    import quadstep.evaluation.cluster as cluster_module
    from quadstep.errors import UsageError

    @contextlib.contextmanager
    def nobody_answers(options, tasks):
        raise UsageError("--scheduler tcp://127.0.0.1:9: no Dask scheduler answers there")
        yield

    monkeypatch.setattr(cluster_module, "SweepClient", nobody_answers)
    path = str(tmp_path / "e.partial.jsonl")
    with pytest.raises(UsageError, match="no Dask scheduler answers"):
        list(RunSweep(_tiny_job, [("sleeps", 0)], ClusterOptions(scheduler="tcp://127.0.0.1:9"),
                      ResultStream(path, "test", {}), inputs=lambda job: (str(tmp_path),)))
    assert not os.path.exists(path)


def _dask(*arguments):
    """`dask scheduler` or `dask worker`, as a user starts them (the venv's `dask` script)."""
    return subprocess.Popen([sys.executable, "-m", "dask", *arguments],
                            env=dict(os.environ, PYTHONPATH=SOURCE),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_evaluate_on_dask_scheduler_and_workers_started_apart(embedded_runs, tmp_path):
    from distributed import Client
    scheduler_file = str(tmp_path / "scheduler.json")
    processes = [_dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                       "--scheduler-file", scheduler_file)]
    try:
        processes += [_dask("worker", "--scheduler-file", scheduler_file, "--nthreads", "1",
                            "--no-dashboard", "--name", f"w{k}") for k in range(2)]
        deadline = time.monotonic() + 120
        while not os.path.exists(scheduler_file):
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        with Client(scheduler_file=scheduler_file, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        runs = _evaluate(tmp_path, "apart.json", "--scheduler", scheduler_file)
        assert _comparable(runs) == _comparable(embedded_runs)
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            process.wait(timeout=60)


def test_finished_results_keeps_the_records_and_reports_the_crashed(capsys):
    # dict() of pairs is a record; dict(5) raises, so that task is recorded as crashed.
    seen = []
    records = FinishedResults(dict, [(0, ([("run", 0)],)), (1, (5,)), (2, ([("run", 2)],))], 1,
                              each=seen.append)
    assert sorted(r["run"] for r in records) == [0, 2] and seen == records
    err = capsys.readouterr().err
    assert "crashed:" in err and "TypeError" in err
