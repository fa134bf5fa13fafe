"""Where a sweep's runs run: a Dask cluster (dask.distributed), one task per run.

`evaluate`, `benchmark` and `collect` open a `SweepClient`: by default an embedded
`LocalCluster` of one worker process per core (`--workers K`), one thread each, which
needs nothing started beforehand; with `--scheduler ADDRESS` (or the environment
variable QUADSTEP_SCHEDULER) a Dask cluster that is already running (`dask scheduler` /
`dask worker`, dask-jobqueue on a batch system: docs/cluster.md), with nothing else
changed.

A task is a module-level function of plain values (a scenario's text, the settings, a
seed; a model set, which is numpy arrays) whose result is plain values (a run's record):
no Drake object crosses a process boundary, and a record does not depend on the worker
that made it. Every worker is prepared once (`PrepareWorker`: quadstep imported, the
planner's compiled search loaded) before it runs a task.

A worker that dies while it runs a task (killed, or ended by its nanny for using too much
memory) is replaced, and the scheduler gives the task to a worker again, up to
ALLOWED_FAILURES times; after that `RunTasks` reports the task as crashed (`Crashed`,
with its reason), and the sweep goes on.
"""

import contextlib
import dataclasses as dc
import logging
import os
import signal
import sys
import threading
import typing

from quadstep.errors import Interrupted, RunFailed, UsageError

SCHEDULER_ENV = "QUADSTEP_SCHEDULER"
# Deaths of a worker running a task that the embedded cluster's scheduler forgives before
# it gives up on the task (distributed.scheduler.allowed-failures; a running cluster's
# scheduler has its own setting, 3 by default).
ALLOWED_FAILURES = 2
# Further attempts at a task that raised on its worker (the sweeps' functions record what a
# run raises, so this covers the rest, such as a worker that could not unpickle the task).
TASK_RETRIES = 1
CRASHED_PREFIX = "crashed: "
# How long the embedded cluster's workers may take to start (a busy machine is slow).
WORKERS_START_TIMEOUT_S = 300


@dc.dataclass
class ClusterOptions:
    """Where a sweep runs (the command-line flags of `add_cluster_arguments`)."""
    # The embedded cluster's worker processes (None: one per core).
    workers: typing.Optional[int] = None
    # A running Dask scheduler: its address (tcp://host:port) or its scheduler file (JSON);
    # None: the embedded cluster.
    scheduler: typing.Optional[str] = None
    # Print the Dask dashboard's address (the embedded cluster serves one only then, and
    # only when bokeh is installed).
    dashboard: bool = False


def add_cluster_arguments(parser, what: str = "simulations"):
    parser.add_argument("--workers", type=int, default=None, metavar="K",
                        help=f"parallel {what}: the embedded Dask cluster's worker processes "
                             f"(default: the machine's cores)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on a running Dask cluster: its scheduler's address "
                             "(tcp://host:8786) or scheduler file (default: $"
                             f"{SCHEDULER_ENV} if set, else an embedded local cluster)")
    parser.add_argument("--dashboard", action="store_true",
                        help="print the Dask dashboard's address (the embedded cluster "
                             "serves one only then, and needs bokeh)")


def cluster_options(args) -> ClusterOptions:
    """The flags of `add_cluster_arguments` (UsageError for --workers with --scheduler).
    QUADSTEP_SCHEDULER is the default scheduler, unless --workers asks for the embedded
    cluster."""
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    if args.scheduler is not None and args.workers is not None:
        raise UsageError("--workers sizes the embedded cluster; a cluster given by "
                         "--scheduler has its own workers: give one or the other")
    scheduler = args.scheduler
    if scheduler is None and args.workers is None:
        scheduler = os.environ.get(SCHEDULER_ENV) or None
    if scheduler is not None:
        _scheduler_target(scheduler)  # a missing scheduler file: refused before any work
    return ClusterOptions(workers=args.workers, scheduler=scheduler, dashboard=args.dashboard)


def _scheduler_target(scheduler: str) -> dict:
    """distributed.Client's keyword for a scheduler's address or scheduler file."""
    if scheduler.endswith(".json") or os.path.isfile(scheduler):
        if not os.path.isfile(scheduler):
            raise UsageError(f"--scheduler {scheduler}: no such scheduler file")
        return {"scheduler_file": scheduler}
    return {"address": scheduler}


class Crashed(typing.NamedTuple):
    """A task that never finished: its worker died ALLOWED_FAILURES + 1 times running it,
    or it raised outside the sweep's function. `reason` starts with CRASHED_PREFIX."""
    reason: str


def is_crashed(record) -> bool:
    """Whether a run record is a crashed run's (`Crashed` made into a record)."""
    return isinstance(record, dict) and str(record.get("reason", "")).startswith(CRASHED_PREFIX)


def _bokeh_available() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


@contextlib.contextmanager
def _startup_protected():
    """While a cluster starts, a Ctrl-C or SIGTERM is held until the workers are up and
    prepared (ending them half-started only adds tracebacks), then interrupts; a second
    SIGTERM interrupts at once."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = []
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def hold(signum, frame):
        if held:
            raise Interrupted(signum)
        held.append(signum)
        print("quadstep: stopping once the cluster has started",
              file=sys.stderr, flush=True)

    for signum in previous:
        signal.signal(signum, hold)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if held:
        raise Interrupted(held[0])


@contextlib.contextmanager
def _interrupts_ignored():
    """SIGINT ignored while the workers are spawned: they start with it ignored, and Python
    keeps an ignored SIGINT ignored, so a Ctrl-C, which a terminal sends to its whole process
    group, reaches only this process, which ends the workers itself. (A Ctrl-C in these
    seconds is lost; PrepareWorker ignores it too, in a worker that replaces a dead one.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def LocalSweepCluster(workers: int = 0, dashboard: bool = False):
    """The embedded cluster: `workers` processes of one thread each, on 127.0.0.1, whose
    scheduler forgives ALLOWED_FAILURES worker deaths per task (more: `scale`) and gives a
    worker a task only when its thread is free (worker-saturation 1.0), so that a worker
    that dies takes only the run it was running with it, not the next one queued on it."""
    import warnings

    import dask
    from distributed import LocalCluster
    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                          "distributed.scheduler.worker-saturation": 1.0}), \
            warnings.catch_warnings():
        # Its internal HTTP server moves to a free port when 8787 is taken: nothing to say.
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            host="127.0.0.1", dashboard_address=":0" if dashboard else None,
                            silence_logs=logging.ERROR)


def _end_workers_now(cluster) -> None:
    """Ends the embedded cluster's worker processes at once (a worker inside a run would
    not stop before its run ends), so that closing the cluster is quick."""
    for nanny in list(cluster.workers.values()):
        nanny.auto_restart = False
        pid = getattr(getattr(nanny, "process", None), "pid", None)
        if pid:
            try:
                os.kill(pid, signal.SIGTERM)
            except OSError:
                pass


def _connect(scheduler: str):
    from distributed import Client
    where = _scheduler_target(scheduler)
    try:
        return Client(timeout=20, **where)
    except (OSError, TimeoutError, ValueError) as e:
        raise UsageError(f"--scheduler {scheduler}: no Dask scheduler answers there "
                         f"({' '.join(str(e).split())})") from None


@contextlib.contextmanager
def SweepClient(options: ClusterOptions, tasks: int):
    """A distributed.Client for a sweep of `tasks` tasks, its workers prepared.

    The embedded cluster has min(workers or cores, tasks) workers, and it ends with the
    `with` block; leaving it by an exception (Ctrl-C, SIGTERM) ends its worker processes
    first. A running cluster (options.scheduler) stays as it is; only the sweep's tasks
    are cancelled (a task already running on a worker finishes there, unseen).
    """
    from distributed import Client

    from quadstep.evaluation.worker_plugin import PrepareWorker

    distributed_logger = logging.getLogger("distributed")
    level = distributed_logger.level
    cluster = client = None
    finished = False
    try:
        if options.scheduler is not None:
            client = _connect(options.scheduler)
            where = f"the Dask cluster at {client.scheduler.address}"
            serve_dashboard = options.dashboard
        else:
            workers = max(1, min(options.workers or os.cpu_count() or 1, tasks))
            # The scheduler logs a worker's death (with its comm's traceback); the sweep
            # records it in the run's record instead.
            distributed_logger.setLevel(logging.ERROR)
            serve_dashboard = options.dashboard and _bokeh_available()
            if options.dashboard and not serve_dashboard:
                print("note: the Dask dashboard needs bokeh (pip install 'bokeh>=3.1'); "
                      "running without it", file=sys.stderr)
            with _startup_protected():
                with _interrupts_ignored():
                    cluster = LocalSweepCluster(0, serve_dashboard)
                    cluster.scale(workers)
                    client = Client(cluster)
                    client.wait_for_workers(workers, timeout=WORKERS_START_TIMEOUT_S)
                client.register_plugin(PrepareWorker(ignore_interrupts=True))
            where = f"an embedded Dask cluster of {workers} worker{'s' * (workers > 1)}"
        if serve_dashboard:
            print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr, flush=True)
        if cluster is None:
            try:
                client.register_plugin(PrepareWorker())
            except Exception as e:
                raise UsageError(f"--scheduler {options.scheduler}: the cluster's workers "
                                 f"cannot run quadstep ({type(e).__name__}: {e}); they need "
                                 f"the same quadstep installed") from None
        print(f"running on {where}", file=sys.stderr, flush=True)
        yield client
        finished = True
    finally:
        try:
            if cluster is not None and not finished:
                _end_workers_now(cluster)
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        finally:
            distributed_logger.setLevel(level)


def _crash_reason(error: BaseException) -> str:
    from distributed import KilledWorker
    if isinstance(error, KilledWorker):
        return (f"{CRASHED_PREFIX}its worker process died {error.allowed_failures + 1} times "
                f"running it (killed, or out of memory); last on {error.last_worker.address}")
    return f"{CRASHED_PREFIX}{type(error).__name__}: {' '.join(str(error).split())}"


def RunTasks(client, function, tasks: typing.Sequence[typing.Tuple[int, tuple]],
             name: typing.Optional[str] = None):
    """Yields (index, function(*arguments)) for every (index, arguments) in `tasks`, as each
    finishes, one task each on the client's cluster; a task that never finishes yields
    (index, Crashed(reason)). Leaving the loop early cancels the tasks not yet done.

    Raises:
        RunFailed: the cluster's scheduler went away (its tasks were cancelled).
    """
    import uuid

    from distributed import as_completed
    from distributed.client import FutureCancelledError

    prefix = name or getattr(function, "__name__", "task")
    token = uuid.uuid4().hex[:8]  # another sweep's tasks on the same cluster are others
    submitted = {}  # future -> index; holding the futures keeps their tasks wanted
    for index, arguments in tasks:
        future = client.submit(function, *arguments, key=f"{prefix}-{token}-{index}",
                               pure=False, retries=TASK_RETRIES)
        submitted[future] = index
    try:
        for future in as_completed(list(submitted)):
            try:
                result = future.result()
            except FutureCancelledError as e:
                raise RunFailed(f"the sweep's tasks were cancelled on the Dask cluster "
                                f"({' '.join(str(e).split())})") from None
            except Exception as e:
                result = Crashed(_crash_reason(e))
            index = submitted.pop(future)
            future.release()
            yield index, result
    finally:
        pending = [f for f in submitted if not f.done()]
        if pending:
            client.cancel(pending)


def FinishedResults(function, tasks: typing.Sequence[typing.Tuple[int, tuple]], workers: int,
                    each: typing.Optional[typing.Callable[[dict], None]] = None) -> list:
    """The records (dicts) of every task in `tasks` that finished, in the order they did, run
    on an embedded cluster of `workers`; a crashed task (or one that returned no record) is
    reported on stderr and left out. `each(record)`, when given, sees each as it arrives."""
    records = []
    with SweepClient(ClusterOptions(workers=workers), len(tasks)) as client:
        for _, result in RunTasks(client, function, tasks):
            if is_crashed(result) or not isinstance(result, dict):
                print("crashed:", result, file=sys.stderr)
                continue
            records.append(result)
            if each is not None:
                each(result)
    return records
