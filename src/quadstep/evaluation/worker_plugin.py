"""`PrepareWorker`: what each Dask worker process does once, before its first task."""

import signal
import threading

from distributed.diagnostics.plugin import WorkerPlugin


def WarmUp() -> None:
    """Imports the simulation's modules and loads the planner's compiled search (from
    numba's cache on disk), so that no task pays for them."""
    import quadstep.diagram  # noqa: F401 (pydrake and every system of the loop)
    import quadstep.evaluation.runs  # noqa: F401
    from quadstep.planning.astar import _compiled
    _compiled()


class PrepareWorker(WorkerPlugin):
    """`WarmUp` once per worker process, when it joins the cluster (and again in a worker
    that replaces a dead one).

    Args:
        ignore_interrupts: the worker leaves Ctrl-C (sent to the terminal's whole process
            group) to the command, which ends the workers itself: no traceback from each
            of them. Only for the embedded cluster's workers.
    """
    name = "quadstep-prepare-worker"

    def __init__(self, ignore_interrupts: bool = False):
        self.ignore_interrupts = ignore_interrupts

    def setup(self, worker):
        if self.ignore_interrupts and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        WarmUp()
