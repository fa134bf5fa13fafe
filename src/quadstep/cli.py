"""The `quadstep` command line (documented in docs/cli.md).

Each command lives beside the code it drives, in a module that provides
`add_arguments(parser)` and `run(args) -> int`. This file only dispatches, so
that adding a command is one line in COMMANDS. Heavy imports (pydrake) happen
inside `run`, so `--help` stays fast.
"""

import argparse
import importlib
import signal
import sys

from quadstep.errors import Interrupted, OutputError, RunFailed, UsageError

# command name -> (module providing add_arguments/run, one-line help)
COMMANDS = {
    "diagram": ("quadstep.world_cli", "write the diagram as Graphviz DOT (and SVG where `dot` exists)"),
    "simulate": ("quadstep.evaluation.cli:simulate", "one closed-loop traversal; prints a summary"),
    "evaluate": ("quadstep.evaluation.cli:evaluate",
                 "every scenario x horizon x attempt; prints a Table II style summary"),
    "benchmark": ("quadstep.evaluation.benchmark",
                  "planners x maps on a suite of random terrains from a distribution file; "
                  "success tables, failure taxonomy, figures"),
    "collect": ("quadstep.evaluation.collect",
                "run the data-collection protocol on the controller surrogate; write a dataset"),
    "track": ("quadstep.controller.track", "the blind controller alone, holding one command (default terrain: open ground)"),
    "stand": ("quadstep.stand", "stand the robot on a scenario's start and export a Meshcat replay"),
    "import-log": ("quadstep.motion_models.import_cli", "turn a robot's footstep log into a quadstep dataset"),
    "fit": ("quadstep.motion_models.fit_cli", "fit the motion models and their ablations; write coefficients and a Table I report"),
    "score": ("quadstep.motion_models.score_cli", "one-step prediction error of a model set on a dataset"),
    "calibrate": ("quadstep.controller.calibrate_cli",
                  "fit the controller surrogate's parameters to a robot's footstep dataset; "
                  "write a calibrated controller configuration and a report"),
    "map": ("quadstep.evaluation.map_run", "build the elevation map and foot costmap during a short blind walk; compare a camera map with the ground truth"),
    "bench": ("quadstep.planning.bench", "benchmarks: `bench planner` times the planner alone on problems from the paper's scenarios"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quadstep",
        description="Perceptive footstep planning for a blind, velocity-commanded quadruped.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (module_name, help_text) in COMMANDS.items():
        # "package.module" provides add_arguments/run; "package.module:x" provides
        # add_x_arguments/run_x (several commands in one module).
        module_name, _, prefix = module_name.partition(":")
        module = importlib.import_module(module_name)
        sub = subparsers.add_parser(name, help=help_text, description=help_text)
        if prefix:
            getattr(module, f"add_{prefix}_arguments")(sub)
            sub.set_defaults(_run=getattr(module, f"run_{prefix}"))
        else:
            module.add_arguments(sub)
            sub.set_defaults(_run=module.run)
    return parser


def _interrupt(signum, frame):
    raise Interrupted(signum)


def _check_numeric_flags(args):
    """The numeric flags' ranges (quadstep/validation.py's ARGUMENT_RULES), before any work."""
    from quadstep.validation import ArgumentProblems
    problems = ArgumentProblems(args.command, args)
    if problems:
        raise UsageError(problems[0])


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # SIGTERM unwinds like Ctrl-C, so that worker pools are terminated and finished
    # work is kept (the default action would end this process alone, orphaning them).
    try:
        previous = signal.signal(signal.SIGTERM, _interrupt)
    except ValueError:  # not the main thread (an embedding program): its own handlers stay
        previous = None
    try:
        _check_numeric_flags(args)
        return int(args._run(args) or 0)
    except UsageError as e:
        print(f"quadstep {args.command}: error: {e}", file=sys.stderr)
        return 2
    except RunFailed as e:
        print(f"quadstep {args.command}: run failed: {e}", file=sys.stderr)
        return 1
    except OutputError as e:
        print(f"quadstep {args.command}: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as e:
        signum = getattr(e, "signum", signal.SIGINT)
        note = getattr(e, "note", None)
        print(f"quadstep {args.command}: interrupted ({signal.Signals(signum).name})"
              + (f"; {note}" if note else ""), file=sys.stderr)
        return 128 + signum
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
