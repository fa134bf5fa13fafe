"""`quadstep calibrate --data DATASET [--out FILE]`: fit the controller surrogate to a robot's
footstep dataset (controller/calibration.py); writes the calibrated controller as a scenario
file and a JSON report."""

import argparse
import dataclasses as dc
import os

from quadstep.errors import UsageError

DEFAULT_OUT = os.path.join("out", "controller", "calibrated.yaml")
DEFAULT_BASELINE = os.path.join("data", "surrogate")
SCENARIO_NAME = "calibrated"


def add_arguments(parser):
    parser.add_argument("--data", required=True, metavar="DATASET",
                        help="the robot's imported footstep dataset (quadstep import-log)")
    parser.add_argument("--out", default=None, metavar="FILE",
                        help=f"scenario file to write, holding scenario '{SCENARIO_NAME}' with "
                             f"the calibrated controller (default: {DEFAULT_OUT}, in the "
                             "working directory)")
    parser.add_argument("--report", default=None, metavar="OUT.json",
                        help="the report: parameters before and after, every statistic of the "
                             "robot and the surrogate (default: --out with .json)")
    parser.add_argument("--baseline", default=None, metavar="DATASET",
                        help="the surrogate's own dataset, whose meta.json names the controller "
                             f"configuration it ran (default: <project>/{DEFAULT_BASELINE})")
    parser.add_argument("--iterations", type=int, default=3, metavar="N",
                        help="rounds of short steady simulations (4 runs of 5 s each) refining "
                             "the foot placement and the gain, then one that verifies the "
                             "result; 0: the direct fit alone (default 3)")
    parser.add_argument("--landing-weight", type=float, default=0.0, metavar="W",
                        help="the share of the landing pair in the x offset and the "
                             "feedforward fitted: 0 matches the four feet's mean x offset, 1 "
                             "the landing pair's alone (default 0)")
    parser.add_argument("--force", action="store_true",
                        help="replace --out and --report when they exist")


def report_path(out: str) -> str:
    root, _ = os.path.splitext(out)
    return root + ".json"


def _check_new_file(path, flag, force, make_parent):
    from quadstep.files import check_output_file
    check_output_file(path, flag, make_parent=make_parent)
    if os.path.exists(path) and not force:
        raise UsageError(f"{flag} {path}: exists; pass --force to replace it, or choose "
                         "another file")


def baseline_config(meta, where):
    """The ControllerConfig recorded in a surrogate dataset's meta.json."""
    from quadstep.scenario import ControllerConfig
    recorded = ((meta or {}).get("controller") or {}).get("config")
    if not isinstance(recorded, dict):
        raise UsageError(f"{where}: its meta.json names no controller configuration "
                         "(controller.config); give a dataset that `quadstep collect` wrote")
    names = {f.name for f in dc.fields(ControllerConfig)}
    unknown = sorted(set(recorded) - names)
    if unknown:
        raise UsageError(f"{where}: its controller configuration has unknown fields {unknown}")
    return ControllerConfig(**recorded)


def format_summary(report) -> str:
    before, after = report["parameters"]["before"], report["parameters"]["after"]
    lines = ["parameter                      before -> after"]
    for name in before:
        if before[name] != after[name]:
            lines.append(f"  {name:28s} {before[name]} -> {after[name]}")
    stats = report["statistics"]
    lines.append(f"step period: robot {stats['target']['step_period_s']:.3f} s, baseline "
                 f"{stats['baseline']['step_period_s']:.3f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from quadstep import resource_path
    from quadstep.controller.calibration import Calibrate, forward_only
    from quadstep.files import JsonOutput, Output, write_outputs, write_text_atomic
    from quadstep.motion_models.dataset import check_velocity_definition, read_dataset
    from quadstep.scenario import DumpScenario, Scenario, Terrain, ValidateScenario
    if args.iterations < 0:
        raise UsageError(f"--iterations must be >= 0, got {args.iterations}")
    if not 0.0 <= args.landing_weight <= 1.0:
        raise UsageError(f"--landing-weight must be in [0, 1], got {args.landing_weight}")
    out = args.out or DEFAULT_OUT
    report_file = args.report or report_path(out)
    if os.path.abspath(report_file) == os.path.abspath(out):
        raise UsageError(f"--report {report_file}: is the same file as --out")
    # The inputs first (cheap reads), so that a bad one leaves no default output folder
    # behind; then the outputs, before the work.
    baseline_dir = args.baseline or resource_path(DEFAULT_BASELINE)
    target = read_dataset(args.data)
    baseline = read_dataset(baseline_dir)
    check_velocity_definition(baseline.meta, target.meta, f"baseline {baseline_dir}",
                              f"dataset {args.data}")
    if forward_only(target).sum() < 20:
        raise UsageError(f"dataset {args.data}: fewer than 20 footsteps with forward-only "
                         "commands; nothing to calibrate on")
    base_config = baseline_config(baseline.meta, f"baseline {baseline_dir}")
    _check_new_file(out, "--out", args.force, make_parent=args.out is None)
    _check_new_file(report_file, "--report", args.force,
                    make_parent=args.report is None and args.out is None)
    config, report = Calibrate(target, baseline, base_config, iterations=args.iterations,
                               progress=lambda text: print(f"calibrate: {text}", flush=True),
                               landing_weight=args.landing_weight)
    scenario = Scenario(description=f"the controller surrogate calibrated to {args.data}",
                        terrain=Terrain(open_ground=True), controller=config)
    problems = ValidateScenario(scenario)
    if problems:   # a fit outside the fields' ranges: the data cannot be matched
        raise UsageError(f"dataset {args.data}: the calibrated controller is not valid: "
                         f"{problems[0]}")
    report.update(data=args.data, data_sha256=target.sha256,
                  baseline=args.baseline or f"<project>/{DEFAULT_BASELINE}",
                  baseline_sha256=baseline.sha256, iterations_asked=args.iterations,
                  landing_weight=args.landing_weight,
                  out=out, scenario=SCENARIO_NAME)
    comment = (f"The controller surrogate calibrated to the footstep dataset {args.data}\n"
               f"(sha256 {target.sha256[:12]}) by `quadstep calibrate`; baseline "
               f"{baseline.sha256[:12]}.\nUse its controller block in any scenario; the "
               f"report is {report_file}.")
    text = DumpScenario(scenario, SCENARIO_NAME, comment)
    write_outputs([Output("--out", out, lambda path: write_text_atomic(path, text)),
                   JsonOutput("--report", report_file, report)])
    print(format_summary(report))
    print(f"wrote {out} (scenario '{SCENARIO_NAME}') and {report_file}")
    return 0
