"""Argument helpers shared by the commands: choosing the scenario.

Writing output files safely is `quadstep.files`.
"""

from quadstep.scenario import LoadScenario


def add_scenario_arguments(parser, default_scenario="scenario_1"):
    parser.add_argument("--scenario-file", default=None, metavar="F",
                        help="scenario YAML file (default: the packaged scenarios/paper.yaml)")
    parser.add_argument("--scenario", default=default_scenario, metavar="NAME",
                        help=f"scenario name in the file (default: {default_scenario})")


def load_scenario_from_args(args):
    return LoadScenario(args.scenario_file, args.scenario)
