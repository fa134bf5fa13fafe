"""One closed-loop run, footstep by footstep: what each replan predicted against what happened.

    .venv/bin/python analysis/trace_run.py --scenario scenario_2 --map camera --seed 0
    .venv/bin/python analysis/trace_run.py --scenario scenario_3 --planner-set "{min_foot_clearance_m: 0.07}"
    .venv/bin/python analysis/trace_run.py --scenario-file DIR/tuning_59.yaml --scenario tuning_59 --map camera --plans

For every replan: its time, first command and status, the CoM at that touchdown, the swing
pair's predicted footholds for the next footstep, where those feet touched down (error =
executed - predicted, world x and y), the height of the feet there, and the touchdowns that
the contract counts as unsafe. This is how the failures described in the README were traced.
"""

import argparse
import dataclasses as dc
import sys

import numpy as np


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario-file", default=None)
    parser.add_argument("--scenario", default="scenario_1")
    parser.add_argument("--map", default="truth", choices=["truth", "camera"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--horizon", type=int, default=5)
    parser.add_argument("--planner-set", default=None, metavar="YAML",
                        help="PlannerConfig fields to override, as in a scenario's planner: "
                             "block, e.g. \"{horizon: 7, foothold_rules: {step_up_margin_m: 0}}\"")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="the planner's model set (default: models/motion/surrogate)")
    parser.add_argument("--plans", action="store_true",
                        help="also print each plan's forward commands, footstep by footstep")
    args = parser.parse_args(argv)

    from pydrake.common.yaml import yaml_load_typed

    from quadstep.evaluation.runs import RunTraversal
    from quadstep.motion_models.dataset import DIAGONAL_FEET
    from quadstep.scenario import LoadScenario, PlannerConfig, ValidateScenario
    scenario = LoadScenario(args.scenario_file, args.scenario)
    if args.planner_set:
        # Typed and merged field by field, as a scenario file's planner: block is.
        scenario = dc.replace(scenario, planner=yaml_load_typed(
            schema=PlannerConfig, data=args.planner_set, defaults=scenario.planner,
            allow_yaml_with_no_schema=False))
        problems = ValidateScenario(scenario)
        if problems:
            parser.error(problems[0])
    outcome = RunTraversal(scenario, args.scenario, horizon=args.horizon, map_source=args.map,
                           seed=args.seed, keep_plans=True, models=args.models)
    result = outcome.result
    print(f"{args.scenario} {args.map} seed {args.seed} N={args.horizon}: {result['reason']}; "
          f"{result['footsteps']} footsteps; model MAE {result['model_mae']}")
    terrain = outcome.traversal.world.terrain
    times = np.array([r.time_s for r in outcome.records])
    print("time  command (vx, vy, yaw)  status      CoM (x, y)       predicted A, B            "
          "error A, B (x, y)                 z A, B")
    for plan in outcome.plans:
        if plan.depth == 0:
            print(f"{plan.time_s:5.2f}  stop                    {plan.status}")
            continue
        k = np.searchsorted(times, plan.time_s + 0.05)   # the touchdown that ends its footstep
        if k >= len(outcome.records):
            continue
        record = outcome.records[k]
        feet_W = record.p_com_W + (record.R_WB @ record.feet_rel_B.T).T
        pair = list(DIAGONAL_FEET[record.swing_diagonal])
        executed = feet_W[pair, :2]
        predicted = plan.footholds_W[0]
        error = executed - predicted
        unsafe = terrain.is_unsafe_foothold(executed[:, 0], executed[:, 1])
        flag = "" if record.swing_diagonal == plan.swing_diagonals[0] else " (other diagonal)"
        if unsafe.any():
            flag += f" UNSAFE at {np.round(executed[unsafe], 3).tolist()}"
        print(f"{plan.time_s:5.2f}  {np.round(plan.commands[0], 2).tolist()!s:22s}  "
              f"{plan.status:10s}  ({record.p_com_W[0]:.3f}, {record.p_com_W[1]:+.3f})  "
              f"({predicted[0, 0]:.3f}, {predicted[0, 1]:+.3f}) ({predicted[1, 0]:.3f}, "
              f"{predicted[1, 1]:+.3f})  ({error[0, 0]:+.3f}, {error[0, 1]:+.3f}) "
              f"({error[1, 0]:+.3f}, {error[1, 1]:+.3f})  "
              f"{feet_W[pair, 2].round(3).tolist()}{flag}"
              + (f"  plan vx {np.round(plan.commands[:, 0], 2).tolist()}" if args.plans else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
