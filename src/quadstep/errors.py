"""The kinds of failure that the command line tells apart, and their exit codes."""

import signal


class UsageError(Exception):
    """Bad usage or bad input: a file, scenario, field or value that is wrong.

    The message is one line that names the problem; the CLI prints it and exits 2.
    """


class RunFailed(Exception):
    """A run itself failed (a fall, a timeout): the CLI prints the reason and exits 1."""


class OutputError(Exception):
    """The work was done but an output could not be written where asked; the message says
    where the result can still be found. The CLI prints it and exits 1."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) or SIGTERM: the CLI exits 128 + the signal's number, after the
    message's `note` (e.g. where the finished runs are kept).

    Args:
        signum: the signal that interrupted.
        note: what was kept and how to resume, or None.
    """

    def __init__(self, signum: int = signal.SIGINT, note: str = None):
        super().__init__(note)
        self.signum = signum
        self.note = note
