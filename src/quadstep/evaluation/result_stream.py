"""ResultStream: a sweep's finished records, on disk as soon as each one finishes.

An interrupted sweep (Ctrl-C, SIGTERM, a crash) keeps every finished run, and a rerun
resumes: the jobs already in the stream are not run again. The stream knows nothing of
how the jobs run (a process pool today, perhaps a cluster later): `RunSweep`
(evaluation/cli.py) feeds it.

The file, `<output>.partial.jsonl` beside the sweep's `--json` output, is JSON lines:

    {"quadstep_partial": 1, "command": "evaluate", "context": {...}}
    {"job": <the job's key>, "record": <its record>}
    ...

A job's key is its canonical JSON, so a job that changes is a new job. The context holds
what else shapes the records (for example the digests of the scenario file and of the model
set): a stream written in another context is refused, naming what differs. Each line is
flushed and synced as it is written; a last line cut short by a crash is dropped on reading.
"""

import json
import os
import signal
import threading
import typing

from quadstep.errors import UsageError

FORMAT_VERSION = 1
PARTIAL_SUFFIX = ".partial.jsonl"


def partial_path(output_path: str) -> str:
    """The stream file beside a sweep's output: e.json -> e.partial.jsonl."""
    return os.path.splitext(output_path)[0] + PARTIAL_SUFFIX


def job_key(job) -> str:
    """A job's identity: its canonical JSON (a job is a tuple of plain values)."""
    return json.dumps(job, sort_keys=True, separators=(",", ":"))


class ResultStream:
    """The finished records of a sweep, streamed to `path`.

    Args:
        path: the stream file (see `partial_path`).
        command: the command that writes it ("evaluate", "benchmark").
        context: plain values, besides the jobs, that shape the records.
    """

    def __init__(self, path: str, command: str, context: typing.Dict[str, typing.Any]):
        self.path = path
        self._header = {"quadstep_partial": FORMAT_VERSION, "command": command,
                        "context": context}
        self._records = {}  # job key -> record, in the file
        self._file = None

    def __len__(self) -> int:
        return len(self._records)

    def open(self) -> typing.Dict[str, dict]:
        """Reads what an earlier run streamed (UsageError if it is another sweep's) and
        opens the file for appending; returns job key -> record."""
        records = self.read()
        # Rewritten whole (atomically), so that a broken last line does not stay behind.
        from quadstep.files import write_text_atomic
        write_text_atomic(self.path, "".join(
            json.dumps(item) + "\n" for item in [self._header] + [
                {"job": k, "record": r} for k, r in self._records.items()]))
        self._file = open(self.path, "a")
        return records

    def read(self) -> typing.Dict[str, dict]:
        """Reads what an earlier run streamed (UsageError if it is another sweep's), without
        writing anything; returns job key -> record."""
        self._records = {}
        lines = []
        if os.path.isfile(self.path):
            with open(self.path) as f:
                lines = f.read().split("\n")
        entries = []
        for number, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                entries.append(json.loads(line))
            except ValueError:
                if number == len(lines) - 1:  # cut short by a crash: that run is redone
                    break
                raise UsageError(f"{self.path}: line {number + 1} is not JSON; delete the file "
                                 f"to start afresh") from None
        if entries:
            self._check_header(entries[0])
            for entry in entries[1:]:
                if not (isinstance(entry, dict) and "job" in entry and "record" in entry):
                    raise UsageError(f"{self.path}: not a quadstep partial-results file; "
                                     f"delete it to start afresh")
                self._records[entry["job"]] = entry["record"]
        return dict(self._records)

    def _check_header(self, header) -> None:
        if not (isinstance(header, dict) and header.get("quadstep_partial") == FORMAT_VERSION):
            raise UsageError(f"{self.path}: not a quadstep partial-results file; delete it "
                             f"to start afresh")
        if header.get("command") != self._header["command"]:
            raise UsageError(f"{self.path}: holds runs of `quadstep {header.get('command')}`, "
                             f"not `quadstep {self._header['command']}`; delete it to start "
                             f"afresh, or write the output elsewhere")
        theirs, ours = header.get("context") or {}, self._header["context"]
        differing = sorted(k for k in set(theirs) | set(ours) if theirs.get(k) != ours.get(k))
        if differing:
            raise UsageError(f"{self.path}: holds runs made with another {' and '.join(differing)}"
                             f"; delete it to start afresh, or write the output elsewhere")

    def add(self, key: str, record: dict) -> None:
        """Appends one finished record, on disk before this returns. Ctrl-C and SIGTERM are
        held until both the file and the count (`len`) have it, so that an interrupted
        sweep reports exactly what it kept: their handlers are swapped for one that notes
        the signal, which is raised again afterwards. (Blocking them with pthread_sigmask
        is not enough: it holds them for this thread only, and a signal that another
        thread of the process, Dask's or tqdm's, receives still interrupts this one.)"""
        noted = []
        swapped = {}
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(signum) is not None:     # None: not set from Python
                    swapped[signum] = signal.signal(signum,
                                                    lambda number, _: noted.append(number))
        try:
            self._file.write(json.dumps({"job": key, "record": record}) + "\n")
            self._file.flush()
            os.fsync(self._file.fileno())
            self._records[key] = record
        finally:
            for signum, handler in swapped.items():
                signal.signal(signum, handler)
            for signum in noted:
                signal.raise_signal(signum)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def finish(self, keys: typing.Iterable[str]) -> bool:
        """After the sweep's output is written: removes the file when it holds nothing but
        the jobs in `keys` (returns True), else keeps it for the jobs of other sweeps."""
        self.close()
        if set(self._records) - set(keys):
            return False
        os.remove(self.path)
        return True
