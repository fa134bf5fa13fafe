"""The two kinds of failure that the command line tells apart (exit codes 2 and 1)."""


class UsageError(Exception):
    """Bad usage or bad input: a file, scenario, field or value that is wrong.

    The message is one line that names the problem; the CLI prints it and exits 2.
    """


class RunFailed(Exception):
    """A run itself failed (a fall, a timeout): the CLI prints the reason and exits 1."""
