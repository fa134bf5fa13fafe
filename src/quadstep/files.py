"""Writing output files safely: nothing half-written is left where a reader looks.

A leaf module (it imports nothing of quadstep but errors), so that the dataset, the
commands and the analysis scripts can all use it.
"""

import json
import os
import shutil
import tempfile

from quadstep.errors import UsageError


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


def check_writable(path: str) -> None:
    """Fails early (exit 2), before a long run, when `path` cannot be written."""
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError(f"{path}: folder '{folder}' does not exist")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"{path}: folder '{folder}' is not writable")


def check_writable_folder(path: str) -> None:
    """Fails early (exit 2) when the folder `path` cannot be written or made (its parent
    must exist); makes it when it is missing."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise UsageError(f"{path}: exists and is not a folder")
    if not os.path.isdir(path):
        check_writable(path)
        os.makedirs(path)
    elif not os.access(path, os.W_OK):
        raise UsageError(f"{path}: folder is not writable")


def write_text_atomic(path: str, text: str) -> None:
    """Writes `text` to `path` through a temporary file, so nothing half-written is left."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_bytes_atomic(path: str, data: bytes) -> None:
    """Writes `data` to `path` through a temporary file, so nothing half-written is left."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.basename(path))
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)  # mkstemp makes files private; outputs are ordinary files
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_json_atomic(path: str, document) -> None:
    write_text_atomic(path, json.dumps(document, indent=2, sort_keys=False) + "\n")


def replace_folder_atomically(tmp: str, path: str, keep_other_files: bool = False) -> None:
    """Moves the finished folder `tmp` to `path`, replacing what was there in one rename.

    Args:
        tmp: a folder beside `path` (same file system) holding the new contents.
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
