"""One blind step-down run, control tick by control tick: what the controller surrogate did.

    .venv/bin/python analysis/blind_stepdown_trace.py --scenario platform_7cm --speed 0.3 --seed 0
    .venv/bin/python analysis/blind_stepdown_trace.py --scenario stairs_down --speed 0.5 \\
        --controller-set "{late_descent_speed_mps: 0.3}" --from 4.0 --to 6.0

Runs analysis/blind_stepdown.py's terrains (`--scenario-file` for others) with the blind
baseline, reading the controller's memory (gait mode, swing phase, which feet it counts as
down, its ground estimate), the feet's contact forces and heights and the trunk's height and
attitude every 5 ms. Prints one line per gait event (lift-off, each touchdown, the end of
each swing and why) and, between `--from` and `--to`, every tick. This is how the falls in
analysis/results/blind_stepdown.md were traced.
"""

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from blind_stepdown import scenario_text  # noqa: E402

LEGS = ("FL", "FR", "RL", "RR")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario-file", default=None)
    parser.add_argument("--scenario", default="platform_7cm")
    parser.add_argument("--speed", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--controller-set", default=None, metavar="YAML")
    parser.add_argument("--from", dest="t_from", type=float, default=None,
                        help="print every tick from this time (s)")
    parser.add_argument("--to", dest="t_to", type=float, default=None)
    args = parser.parse_args(argv)

    from pydrake.systems.analysis import Simulator

    from quadstep import aliengo
    from quadstep.controller.trot import TrotMemory
    from quadstep.diagram import MakeTraversalDiagram
    from quadstep.evaluation import metrics
    from quadstep.evaluation.runs import PerturbedStart
    from quadstep.scenario import LoadScenario, LoadScenarioFromString

    if args.scenario_file:
        scenario = LoadScenario(args.scenario_file, args.scenario)
        if args.controller_set:
            import dataclasses as dc

            from pydrake.common.yaml import yaml_load_typed

            from quadstep.scenario import ControllerConfig
            scenario = dc.replace(scenario, controller=yaml_load_typed(
                schema=ControllerConfig, data=args.controller_set, defaults=scenario.controller,
                allow_yaml_with_no_schema=False))
    else:
        scenario = LoadScenarioFromString(scenario_text(args.controller_set), args.scenario)
    run_scenario = PerturbedStart(scenario, args.seed)
    traversal = MakeTraversalDiagram(run_scenario, planner="blind", blind_speed=args.speed,
                                     seed=args.seed)
    plant, robot = traversal.world.plant, traversal.world.robot
    terrain = traversal.world.terrain
    blind_robot = traversal.station.robot
    simulator = Simulator(traversal.diagram)
    root = simulator.get_mutable_context()
    plant_context = plant.GetMyContextFromRoot(root)
    controller_context = blind_robot.controller.GetMyContextFromRoot(root)
    forces_context = blind_robot.foot_forces.GetMyContextFromRoot(root)
    trunk = plant.GetBodyByName("trunk", robot)
    feet = [plant.GetFrameByName(name, robot) for name in aliengo.FOOT_FRAME_NAMES]
    simulator.Initialize()
    dt = scenario.controller.control_period_s
    previous = None
    t = 0.0
    print("time   event")
    while t < scenario.time_limit:
        t += dt
        simulator.AdvanceTo(t)
        m = TrotMemory(controller_context.get_discrete_state(0).value().copy())
        forces = blind_robot.foot_forces.get_output_port().Eval(forces_context)
        X_WB = trunk.EvalPoseInWorld(plant_context)
        p = X_WB.translation()
        roll, pitch = np.degrees(metrics.roll_pitch_of(X_WB.rotation().matrix()))
        p_WF = np.array([f.CalcPoseInWorld(plant_context).translation() for f in feet])
        ground_under = np.array([terrain.height_at(x, y) for x, y in p_WF[:, :2]])
        foot_clear = p_WF[:, 2] - aliengo.FOOT_RADIUS_M - ground_under
        ground_trunk = terrain.height_at(p[0], p[1])
        tau = m.tau_feedforward.reshape(4, 3)
        # The foot forces that the feed-forward torques ask for (tau = -J^T f), world z, and
        # each leg's hip-to-foot length (its reach is 0.474 m at the knee's limit).
        q_joints = np.array([plant.GetJointByName(n, robot).get_angle(plant_context)
                             for n in aliengo.JOINT_NAMES])
        p_BF, J = aliengo.leg_kinematics(q_joints)
        f_B = np.array([-np.linalg.solve(J[k].T, tau[k]) for k in range(4)])
        f_z_asked = (f_B @ X_WB.rotation().matrix().T)[:, 2]
        leg_m = np.linalg.norm(p_BF - aliengo.HIP_OFFSETS_B, axis=1)
        now = dict(mode=int(m.gait_mode), diagonal=int(m.gait_diagonal),
                   down=m.foot_down > 0.5, landed=m.landed > 0.5)
        row = (f"{t:6.3f} x {p[0]:.3f} y {p[1]:+.3f} z {p[2]:.3f} (above ground {p[2] - ground_trunk:.3f}, "
               f"est {p[2] - m.ground_z:.3f}) roll {roll:+5.1f} pitch {pitch:+5.1f} | "
               f"mode {'SW' if now['mode'] else 'FS'}{now['diagonal']} s {m.swing_phase:.2f} "
               f"ground_z {m.ground_z:+.3f} | down {''.join('1' if d else '.' for d in now['down'])} "
               f"F {np.round(forces).astype(int).tolist()} foot gap (mm) "
               f"{np.round(1000 * foot_clear).astype(int).tolist()} "
               f"foot x {np.round(p_WF[:, 0], 2).tolist()} "
               f"foot y {np.round(p_WF[:, 1], 2).tolist()} "
               f"asked fz {np.round(f_z_asked).astype(int).tolist()} "
               f"leg (mm) {np.round(1000 * leg_m).astype(int).tolist()}")
        if args.t_from is not None and args.t_from <= t <= (args.t_to or 1e9):
            print(row)
        elif previous is not None:
            events = []
            if now["mode"] != previous["mode"]:
                events.append("lift diagonal " + str(now["diagonal"]) if now["mode"] else
                              "full stance")
            for k in range(4):
                if now["down"][k] != previous["down"][k]:
                    events.append(f"{LEGS[k]} {'down' if now['down'][k] else 'up'}")
            if events:
                print(f"{'; '.join(events):40s} {row}")
        previous = now
        why = metrics.fall_reason(p, X_WB.rotation().matrix(), terrain)
        if why is not None:
            print(f"FELL at {t:.3f} s: {why}")
            return 1
        if np.hypot(p[0] - scenario.goal.x, p[1] - scenario.goal.y) <= scenario.goal_tolerance:
            print(f"reached the goal at {t:.3f} s")
            return 0
    print("time limit")
    return 1


if __name__ == "__main__":
    sys.exit(main())
