"""Helpers shared by the commands: choosing the scenario, Meshcat, progress on stderr.

Checking and writing output files is `quadstep.files`.
"""

import logging
import sys

from quadstep.scenario import LoadScenario


def add_scenario_arguments(parser, default_scenario="scenario_1"):
    parser.add_argument("--scenario-file", default=None, metavar="F",
                        help="scenario YAML file (default: the packaged scenarios/paper.yaml)")
    parser.add_argument("--scenario", default=default_scenario, metavar="NAME",
                        help=f"scenario name in the file (default: {default_scenario})")


def load_scenario_from_args(args):
    return LoadScenario(args.scenario_file, args.scenario)


def StartMeshcatFor(live: bool):
    """A Meshcat server. `live`: the user watches it, and Drake prints its address; else it
    only records a replay (`--html`), and its address, gone when the command ends, is not
    printed."""
    from pydrake.geometry import Meshcat, StartMeshcat
    if live:
        return StartMeshcat()
    drake_logger = logging.getLogger("drake")
    level = drake_logger.level
    drake_logger.setLevel(logging.WARNING)  # "Meshcat listening for connections at ..."
    try:
        return Meshcat()
    finally:
        drake_logger.setLevel(level)


def SimulationProgress(time_limit_s: float, stream=None):
    """A progress bar of simulated time against `time_limit_s`, on `stream` (default:
    stderr) and only when that is a terminal. Call `.update_to(t)` with the simulated
    time; close it (or use it as a context manager) at the end."""
    from tqdm import tqdm

    stream = sys.stderr if stream is None else stream

    class _Progress(tqdm):
        def update_to(self, t: float) -> None:
            self.update(min(t, self.total) - self.n)

    return _Progress(total=time_limit_s, desc="simulated", unit="s", file=stream,
                     disable=not stream.isatty(), leave=False,
                     bar_format="{desc} {n:.1f} of {total:.1f} s |{bar}| {elapsed} wall")
