"""Every output path is checked before the work (exit 2, one line), results are rescued when
writing still fails at the end, and datasets and model sets are replaced only with --force.

The commands run on settings so short that, were a check missing, the command would go
ahead, finish in a second or two and then fail (or write) where it must not.
"""

import errno
import io
import json
import os
import shutil
import stat

import pytest

from quadstep import resource_path
from quadstep.cli import main
from quadstep.errors import OutputError, UsageError
from quadstep.files import Output, folder_digest, write_outputs, write_text_atomic

SAMPLE_DATA = resource_path("tests", "data", "surrogate_sample")
MODELS = resource_path("models", "motion", "surrogate")
ALIENGO_LOG = resource_path("tests", "data", "aliengo_excerpts", "2023-02-05-steady.csv")
TINY_SCENARIO = "tiny:\n  time_limit: 0.5\n"


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY_SCENARIO)
    return ["--scenario-file", str(path), "--scenario", "tiny"]


# command -> (arguments before the output flag, given the tiny scenario's flags and a
# scratch folder; the file outputs; the folder outputs)
COMMANDS = {
    "simulate": (lambda tiny, tmp: ["simulate", *tiny, "--planner", "blind"],
                 ["--json", "--html"], []),
    "evaluate": (lambda tiny, tmp: ["evaluate", *tiny, "--planner", "blind", "--attempts", "1",
                                    "--workers", "1"], ["--json"], []),
    "track": (lambda tiny, tmp: ["track", "--vx", "0.2", "--duration", "0.2"],
              ["--json", "--log"], []),
    "stand": (lambda tiny, tmp: ["stand", *tiny, "--duration", "0.1"], ["--json", "--html"], []),
    "map": (lambda tiny, tmp: ["map", *tiny, "--source", "truth", "--motion", "kinematic"],
            ["--json", "--png"], []),
    "score": (lambda tiny, tmp: ["score", "--models", MODELS, "--data", SAMPLE_DATA],
              ["--json"], []),
    "fit": (lambda tiny, tmp: ["fit", "--data", SAMPLE_DATA, "--out", str(tmp / "m")],
            ["--report"], []),
    "fit --out": (lambda tiny, tmp: ["fit", "--data", SAMPLE_DATA], [], ["--out"]),
    "import-log": (lambda tiny, tmp: ["import-log", "--format", "aliengo-footsteps", ALIENGO_LOG],
                   [], ["--out"]),
    "collect": (lambda tiny, tmp: ["collect", "--workers", "1", "--limit", "1",
                                   "--steady-hold", "0.3"], [], ["--out"]),
    "diagram": (lambda tiny, tmp: ["diagram", *tiny], [], ["--out"]),
    "bench planner": (lambda tiny, tmp: ["bench", "planner", "--scenario-file", tiny[1],
                                         "--scenario", "tiny", "--horizons", "1", "--repeats",
                                         "1"], ["--json"], []),
}


def _unwritable_folder(tmp_path):
    """A folder this process cannot create files in: a 0500 folder, or for root (whom
    permission bits do not stop) a file system that refuses, /sys."""
    if os.geteuid() == 0:
        if not os.path.isdir("/sys"):
            pytest.skip("no folder that root cannot write")
        return "/sys"
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(stat.S_IRUSR | stat.S_IXUSR)
    return str(folder)


def _bad_paths(kind, tmp_path):
    """(label, path) of outputs that cannot be written, for a file or a folder output."""
    existing_folder = tmp_path / "a_folder"
    existing_folder.mkdir()
    existing_file = tmp_path / "README.md"
    existing_file.write_text("# a committed file\n")
    paths = [("missing folder", str(tmp_path / "missing" / "out.x")),
             ("/proc", "/proc/quadstep_out.x"),
             ("unwritable folder", os.path.join(_unwritable_folder(tmp_path), "out.x"))]
    if kind == "file":
        paths.append(("existing folder", str(existing_folder)))
        paths.append(("the current folder", "."))
    else:
        paths.append(("existing file", str(existing_file)))
    return paths


CASES = [(command, flag, kind) for command, (_, files, folders) in COMMANDS.items()
         for flag, kind in [(f, "file") for f in files] + [(f, "folder") for f in folders]]


@pytest.mark.parametrize("command, flag, kind", CASES, ids=[f"{c} {f}" for c, f, _ in CASES])
def test_a_bad_output_path_is_refused_before_the_work(command, flag, kind, tiny, tmp_path,
                                                      capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    arguments = COMMANDS[command][0](tiny, tmp_path)
    for label, path in _bad_paths(kind, tmp_path):
        code = main(arguments + [flag, path])
        captured = capsys.readouterr()
        error = captured.err.strip()
        assert code == 2, (label, path, error)
        assert len(error.splitlines()) == 1 and "Traceback" not in error, (label, error)
        assert flag in error and path in error, (label, error)
        assert not os.path.exists(tmp_path / "missing"), label
        assert not os.path.exists(tmp_path / "m"), label  # fit did not run
        assert os.path.isfile(tmp_path / "README.md"), label


def test_diagram_refuses_the_committed_readme_and_leaves_it_alone(capsys):
    readme = resource_path("README.md")
    before = open(readme, "rb").read()
    assert main(["diagram", "--out", readme]) == 2
    assert "is a file" in capsys.readouterr().err
    assert open(readme, "rb").read() == before


def test_an_output_that_fails_at_the_end_is_saved_elsewhere_and_named(tmp_path):
    folder = tmp_path / "gone"
    folder.mkdir()
    target = folder / "run.json"
    good = tmp_path / "ok.json"
    outputs = [Output("--json", str(target), lambda p: write_text_atomic(p, "{}\n"),
                      note="every run is also in e.partial.jsonl"),
               Output("--html", str(good), lambda p: write_text_atomic(p, "<html/>"))]
    folder.rmdir()  # after the early check, the folder became a file
    folder.write_text("")
    with pytest.raises(OutputError) as failure:
        write_outputs(outputs)
    message = str(failure.value)
    assert "--json" in message and str(target) in message and "e.partial.jsonl" in message
    rescued = message.split("saved instead in ")[1].split(";")[0]
    assert open(rescued).read() == "{}\n"
    assert good.read_text() == "<html/>"  # the other outputs are still written
    shutil.rmtree(os.path.dirname(rescued))


def test_a_dataset_that_cannot_be_written_exits_1_and_says_where_it_is(
        tmp_path, capsys, monkeypatch):
    from quadstep.motion_models import dataset
    out = tmp_path / "real"
    write = dataset.write_dataset

    def full_disk(path, samples, meta):
        if os.path.abspath(path) == str(out):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return write(path, samples, meta)
    monkeypatch.setattr(dataset, "write_dataset", full_disk)
    assert main(["import-log", "--format", "aliengo-footsteps", ALIENGO_LOG,
                 "--out", str(out)]) == 1
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "No space left" in error and str(out) in error
    rescued = error.split("saved instead in ")[1].split(";")[0]
    assert len(dataset.read_dataset(rescued)) > 0
    shutil.rmtree(os.path.dirname(rescued))


# Protected outputs: an existing dataset or model set is replaced only with --force.

def _copy(source, destination):
    shutil.copytree(source, destination)
    return folder_digest(str(destination))


@pytest.mark.parametrize("command", [
    ["collect", "--workers", "1", "--limit", "1", "--steady-hold", "0.3"],
    ["import-log", "--format", "aliengo-footsteps", ALIENGO_LOG]])
def test_an_existing_dataset_is_not_replaced_without_force(command, tmp_path, capsys):
    dataset = tmp_path / "dataset"
    digest = _copy(SAMPLE_DATA, dataset)
    assert main(command + ["--out", str(dataset)]) == 2
    assert "already holds a dataset" in capsys.readouterr().err
    assert folder_digest(str(dataset)) == digest
    # Nor is a folder of anything else, even with --force.
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine\n")
    assert main(command + ["--out", str(other), "--force"]) == 2
    assert "does not hold a dataset" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "mine\n"


def test_import_log_replaces_a_dataset_with_force(tmp_path):
    dataset = tmp_path / "dataset"
    digest = _copy(SAMPLE_DATA, dataset)
    assert main(["import-log", "--format", "aliengo-footsteps", ALIENGO_LOG,
                 "--out", str(dataset), "--force"]) == 0
    assert folder_digest(str(dataset)) != digest


def test_fit_does_not_replace_a_model_set_without_force(tmp_path, capsys):
    # (With --force it does: tests/test_motion_models.py refits into the same folder.)
    models = tmp_path / "models"
    digest = _copy(MODELS, models)
    assert main(["fit", "--data", SAMPLE_DATA, "--out", str(models)]) == 2
    assert "already holds a model set" in capsys.readouterr().err
    assert folder_digest(str(models)) == digest


def test_collect_and_fit_by_default_write_outside_the_committed_folders(tmp_path, monkeypatch):
    from quadstep.cli import build_parser
    from quadstep.motion_models.fit_cli import DEFAULT_OUT as FIT_OUT
    committed = {path: folder_digest(path) for path in (MODELS, resource_path("data", "surrogate"))}
    monkeypatch.chdir(tmp_path)
    assert main(["collect", "--workers", "1", "--limit", "1", "--steady-hold", "0.3"]) == 0
    dataset = tmp_path / "out" / "dataset"
    assert sorted(os.listdir(dataset)) == ["footsteps.csv", "meta.json"]
    # An ordinary folder, as the umask makes it (not mkdtemp's 0700).
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(os.stat(dataset).st_mode) == 0o777 & ~mask
    assert build_parser().parse_args(["fit"]).out is None
    assert FIT_OUT == os.path.join("out", "models")
    assert {path: folder_digest(path) for path in committed} == committed


# What the commands print.

class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_simulation_progress_shows_simulated_time_only_on_a_terminal():
    from quadstep.cli_common import SimulationProgress
    terminal, pipe = _Terminal(), io.StringIO()
    for stream in (terminal, pipe):
        with SimulationProgress(40.0, stream) as progress:
            progress.update_to(12.5)
            progress.refresh()
    assert "12.5 of 40.0 s" in terminal.getvalue()
    assert pipe.getvalue() == ""


def test_a_replay_only_meshcat_does_not_announce_its_address(tiny, tmp_path, capfd, caplog):
    html = tmp_path / "run.html"
    assert main(["simulate", *tiny, "--planner", "blind", "--html", str(html)]) == 1  # time limit
    captured = capfd.readouterr()
    # Drake logs through Python's logging (which pytest captures) or straight to stderr.
    printed = captured.out + captured.err + "".join(r.getMessage() for r in caplog.records)
    assert "listening" not in printed
    assert html.stat().st_size > 0


@pytest.mark.parametrize("command", ["track", "map", "collect", "fit", "simulate", "evaluate"])
def test_help_names_every_default(command):
    import argparse

    from quadstep.cli import build_parser
    sub = build_parser()._subparsers._group_actions[0].choices[command]
    missing = [action.option_strings[0] for action in sub._actions
               if action.option_strings and action.help not in (None, argparse.SUPPRESS)
               and not isinstance(action, (argparse._HelpAction, argparse._StoreTrueAction))
               and not action.required and "default" not in action.help]
    assert missing == []


def test_bench_planner_help_shows_only_what_a_user_sets(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "planner", "--help"])
    text = capsys.readouterr().out
    assert "--horizons" in text and "--json" in text
    for internal in ("--speeds", "--step", "--no-widened", "--lateral", "--yaw-rates",
                     "--goal-lateral-tolerance"):
        assert internal not in text


def test_a_refused_collect_leaves_nothing_behind(tmp_path):
    dataset = tmp_path / "dataset"
    shutil.copytree(SAMPLE_DATA, dataset)
    assert main(["collect", "--out", str(dataset), "--workers", "1", "--limit", "1"]) == 2
    assert sorted(os.listdir(tmp_path)) == ["dataset"]  # no dataset.parts either


def test_written_json_is_standard_even_with_non_finite_values(tmp_path):
    import json as json_module
    from quadstep.files import write_json_atomic
    path = tmp_path / "out.json"
    write_json_atomic(str(path), {"mae": float("nan"), "runs": [1.0, float("inf"), (2, -float("inf"))]})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json_module.loads(text, parse_constant=lambda c: pytest.fail(c)) == {
        "mae": None, "runs": [1.0, None, [2, None]]}


def test_a_default_output_folder_is_checked_without_making_anything(tmp_path):
    from quadstep.files import check_output_file, check_output_folder
    dataset = tmp_path / "out" / "more" / "dataset"
    check_output_folder(str(dataset), "--out", replaced=True, make_parent=True)
    check_output_file(str(tmp_path / "out" / "c.yaml"), "--out", make_parent=True)
    assert os.listdir(tmp_path) == []       # the writers make the folders, not the check
    with pytest.raises(UsageError, match="does not exist"):
        check_output_folder(str(dataset), "--out", replaced=True)
    (tmp_path / "out").write_text("a file")
    with pytest.raises(UsageError, match="is not a folder"):
        check_output_folder(str(dataset), "--out", replaced=True, make_parent=True)
