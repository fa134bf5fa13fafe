"""Output files and folders: checked before the work, written so that nothing is lost.

Every command's outputs (`--json`, `--html`, `--png`, `--out`, ...) go through here:

- `check_output_file` and `check_output_folder`, called before any work, refuse (exit 2,
  one line) a path that is a folder where a file is wanted (or the other way round), a
  missing or unwritable folder, a file system that refuses to create files (read-only,
  /proc): they create and delete a probe file where the output will be written.
- `check_replaceable_folder` protects datasets and model sets: an existing one is replaced
  only with `--force`, and a folder holding anything else is never replaced.
- `write_atomically` and the helpers on it write to a temporary file in the same folder,
  then rename it into place, so a reader never sees half a file.
- `write_outputs` writes a command's outputs at the end; where one still cannot be
  written, it saves it in the system's temporary folder and raises one OutputError naming
  where it went (exit 1).

A leaf module (it imports nothing of quadstep but errors), so that the dataset, the
commands and the analysis scripts can all use it.
"""

import dataclasses as dc
import hashlib
import json
import math
import os
import shutil
import tempfile
import typing

from quadstep.errors import OutputError, UsageError


def read_json_if_present(path: str):
    """The JSON document at `path`, or None when there is no such file; UsageError naming
    the file when it is not valid JSON."""
    if not os.path.isfile(path):
        return None
    try:
        with open(path) as f:
            return json.load(f)
    except ValueError as e:
        raise UsageError(f"{path}: not valid JSON ({e})") from None


def _named(flag: str, path: str) -> str:
    return f"{flag} {path}" if flag else str(path)


def _probe(folder: str, flag: str, path: str) -> None:
    """Creates and removes a file in `folder`: the only test that a write there works
    (permission bits say nothing to root, nor about read-only or virtual file systems)."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".quadstep-probe-")
        os.close(fd)
        os.remove(probe)
    except OSError as e:
        raise UsageError(f"{_named(flag, path)}: cannot create a file in the folder '{folder}' "
                         f"({e.strerror or e})") from None


def _check_parent(path: str, flag: str, make: bool = False) -> str:
    """The folder that `path` is written in, which must exist. With `make`, the folder may
    be missing (the writers make it): then its nearest existing ancestor is returned, and
    nothing is made here, so a check that fails later leaves no empty folder behind."""
    folder = os.path.dirname(os.path.abspath(path))
    if make:
        while not os.path.lexists(folder) and os.path.dirname(folder) != folder:
            folder = os.path.dirname(folder)
    if not os.path.exists(folder):
        raise UsageError(f"{_named(flag, path)}: the folder '{folder}' does not exist")
    if not os.path.isdir(folder):
        raise UsageError(f"{_named(flag, path)}: '{folder}' is not a folder")
    return folder


def check_output_file(path: str, flag: str = "", make_parent: bool = False) -> None:
    """Fails (UsageError, exit 2) before the work when a file cannot be written at `path`.

    Args:
        path: the output file.
        flag: the option that named it (e.g. "--json"), for the message.
        make_parent: its folder may be missing (for a default such as out/controller/...):
            the writer makes it.
    """
    if not path:
        raise UsageError(f"{flag or 'output'}: the path is empty")
    if os.path.isdir(path):
        raise UsageError(f"{_named(flag, path)}: is a folder; give the path of a file")
    if os.path.lexists(path) and not os.path.isfile(path):
        raise UsageError(f"{_named(flag, path)}: exists and is not a regular file")
    _probe(_check_parent(path, flag, make_parent), flag, path)


def check_output_folder(path: str, flag: str = "", replaced: bool = False,
                        make_parent: bool = False) -> None:
    """Fails (UsageError, exit 2) before the work when the folder `path` cannot be written.

    Args:
        path: the output folder; it may be missing if its parent exists (it is made when
            written).
        flag: the option that named it, for the message.
        replaced: the folder is written whole beside itself and renamed into place (a
            dataset, a model set), so it is its parent that must be writable.
        make_parent: its parent may be missing (for a default such as out/dataset): the
            writer makes it; the check makes nothing.
    """
    if not path:
        raise UsageError(f"{flag or 'output'}: the path is empty")
    if os.path.lexists(path) and not os.path.isdir(path):
        raise UsageError(f"{_named(flag, path)}: is a file; give the path of a folder")
    if os.path.isdir(path) and not replaced:
        _probe(path, flag, path)
    else:
        _probe(_check_parent(path, flag, make_parent), flag, path)


def check_replaceable_folder(path: str, flag: str, *, what: str,
                             markers: typing.Sequence[str], force: bool,
                             make_parent: bool = False) -> None:
    """`check_output_folder` for a folder written whole (a dataset, a model set), which
    also refuses to replace what is there: an existing `what` (a folder holding every
    file in `markers`) without `force`, and a non-empty folder of anything else at all."""
    check_output_folder(path, flag, replaced=True, make_parent=make_parent)
    if not os.path.isdir(path) or not os.listdir(path):
        return
    if all(os.path.isfile(os.path.join(path, marker)) for marker in markers):
        if not force:
            raise UsageError(f"{_named(flag, path)}: already holds a {what}; pass --force to "
                             f"replace it, or choose another folder")
        return
    raise UsageError(f"{_named(flag, path)}: is a folder that does not hold a {what} "
                     f"(no {' and '.join(markers)}); choose a new or empty folder")


def folder_digest(path: str) -> str:
    """The sha256 of a folder's regular files (names and bytes, hidden files left out): a
    short identity of, e.g., a model set's contents."""
    h = hashlib.sha256()
    for name in sorted(os.listdir(path)):
        full = os.path.join(path, name)
        if name.startswith(".") or not os.path.isfile(full):
            continue
        h.update(name.encode() + b"\0")
        with open(full, "rb") as f:
            h.update(hashlib.sha256(f.read()).digest())
    return h.hexdigest()


def file_digest(path: str) -> str:
    """The sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_atomically(path: str, write: typing.Callable[[str], None]) -> None:
    """Runs write(temporary_path) for a temporary file beside `path`, then renames it to
    `path`, so nothing half-written is ever found there."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.basename(path))
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes files private; outputs are not
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_bytes_atomic(path: str, data: bytes) -> None:
    """Writes `data` to `path` through a temporary file, so nothing half-written is left."""
    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
    write_atomically(path, write)


def write_text_atomic(path: str, text: str) -> None:
    """Writes `text` to `path` through a temporary file, so nothing half-written is left."""
    write_bytes_atomic(path, text.encode("utf-8"))


def finite_json(value):
    """`value` with every non-finite float (NaN, inf) replaced by None (JSON's null): what
    the commands write must be standard JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def json_text(document) -> str:
    """`document` as the commands write JSON: indented, one trailing newline; a NaN or an
    infinity becomes null (never the non-standard NaN)."""
    return json.dumps(finite_json(document), indent=2, sort_keys=False, allow_nan=False) + "\n"


def write_json_atomic(path: str, document) -> None:
    write_text_atomic(path, json_text(document))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def make_folder_beside(path: str) -> str:
    """A new, empty temporary folder beside `path` (same file system, so it can be renamed
    onto it), with an ordinary folder's permissions (mkdtemp's are 0700)."""
    path = os.path.abspath(path)
    parent = os.path.dirname(path)
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(dir=parent, prefix=".tmp-" + os.path.basename(path))
    os.chmod(tmp, 0o777 & ~_umask())
    return tmp


def replace_folder_atomically(tmp: str, path: str, keep_other_files: bool = False) -> None:
    """Moves the finished folder `tmp` to `path`, replacing what was there in one rename.

    Args:
        tmp: a folder beside `path` (same file system) holding the new contents
            (see `make_folder_beside`).
        path: the destination; an existing folder there is replaced.
        keep_other_files: copy the old folder's files that `tmp` lacks (e.g. a README).
    """
    if not os.path.isdir(path):
        os.replace(tmp, path)
        return
    if keep_other_files:
        for entry in os.listdir(path):
            if not os.path.exists(os.path.join(tmp, entry)):
                shutil.copy2(os.path.join(path, entry), os.path.join(tmp, entry))
    old = path + ".old-" + os.path.basename(tmp)
    os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


@dc.dataclass
class Output:
    """One output of a command, for `write_outputs`.

    Attributes:
        flag: the option that named it ("--json"), for messages.
        path: where it goes.
        write: write(destination_path) writes it (atomically) to any path.
        note: where else the result can be found, said when writing fails (e.g. a
            streamed partial file).
    """
    flag: str
    path: str
    write: typing.Callable[[str], None]
    note: typing.Optional[str] = None


def JsonOutput(flag: str, path: str, document, note: typing.Optional[str] = None) -> Output:
    """The Output of a JSON document, written as `write_json_atomic` writes it."""
    return Output(flag, path, lambda destination: write_json_atomic(destination, document), note)


def write_outputs(outputs: typing.Iterable[Output]) -> None:
    """Writes every output. One that fails (the early check passed, but the disk filled or
    the folder went away) is saved in a new folder under the system's temporary folder
    instead; after trying them all, one OutputError (exit 1) says what failed and where
    each result can still be found."""
    problems = []
    for output in outputs:
        try:
            output.write(output.path)
            continue
        except OSError as e:
            problem = f"{_named(output.flag, output.path)}: cannot write ({e.strerror or e})"
        name = os.path.basename(os.path.normpath(output.path)) or "output"
        try:
            rescue = os.path.join(tempfile.mkdtemp(prefix="quadstep-unsaved-"), name)
            output.write(rescue)
            problem += f"; saved instead in {rescue}"
        except OSError as e:
            problem += f"; not saved elsewhere either ({e.strerror or e})"
        if output.note:
            problem += f"; {output.note}"
        problems.append(problem)
    if problems:
        raise OutputError("; ".join(problems))
