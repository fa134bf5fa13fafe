"""One closed-loop run's controller surrogate, tick by tick over a time window: the trunk's
position, roll and pitch, each foot's height above the terrain and x, the gait's state and the
feed-forward joint torques. How the stair-descent falls were traced (analysis/README.md).

    .venv/bin/python analysis/trace_controller.py --scenario-file DUMP/tuning_7.yaml \
        --scenario tuning_7 --from 2.85 --to 3.05

DUMP: `quadstep benchmark --terrains 30 --first-seed 0 --tag tuning --dump DUMP ...` writes
the tuning terrains as scenario files.
"""

import argparse
import sys

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario-file", default=None)
    parser.add_argument("--scenario", default="scenario_1")
    parser.add_argument("--map", default="truth", choices=["truth", "camera"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--from", dest="start", type=float, default=0.0, metavar="S")
    parser.add_argument("--to", dest="end", type=float, default=1.0, metavar="S")
    parser.add_argument("--every", type=float, default=0.005, metavar="S",
                        help="print period (s; default the controller's 5 ms)")
    args = parser.parse_args(argv)
    if not args.end > args.start >= 0.0 or args.every <= 0.0:
        parser.error("need 0 <= --from < --to and --every > 0")

    from pydrake.systems.analysis import Simulator

    from quadstep.controller.surrogate import ControllerSurrogate
    from quadstep.controller.trot import TrotMemory
    from quadstep.diagram import MakeTraversalDiagram
    from quadstep.evaluation.runs import PerturbedStart
    from quadstep.scenario import LoadScenario
    scenario = PerturbedStart(LoadScenario(args.scenario_file, args.scenario), args.seed)
    traversal = MakeTraversalDiagram(scenario, planner="astar", horizon=scenario.planner.horizon,
                                     map_source=args.map, models=None, blind_speed=0.5,
                                     seed=args.seed, meshcat=None)

    def systems(diagram):
        for system in diagram.GetSystems():
            yield system
            if hasattr(system, "GetSystems"):
                yield from systems(system)

    controller = next(s for s in systems(traversal.diagram) if isinstance(s, ControllerSurrogate))
    simulator = Simulator(traversal.diagram)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    plant, terrain = traversal.world.plant, traversal.world.terrain
    plant_context = plant.GetMyContextFromRoot(context)
    controller_context = controller.GetMyContextFromRoot(context)
    trunk = plant.GetBodyByName("trunk", traversal.world.robot)
    from quadstep.aliengo import FOOT_FRAME_NAMES
    feet = [plant.GetFrameByName(name, traversal.world.robot) for name in FOOT_FRAME_NAMES]
    print("time   trunk x, y       roll  pitch  gait swing phase  feet above ground (FL FR RL RR)  feet x"
          "                      tau feed-forward (N m, FL FR RL RR x 3)")
    t = args.start
    simulator.AdvanceTo(t)
    while t < args.end - 1e-9:
        t = min(args.end, t + args.every)
        simulator.AdvanceTo(t)
        memory = TrotMemory(np.array(controller_context.get_discrete_state(0).get_value()))
        X_WB = trunk.EvalPoseInWorld(plant_context)
        R, p_trunk = X_WB.rotation().matrix(), X_WB.translation()
        roll, pitch = np.degrees(np.arctan2(R[2, 1], R[2, 2])), np.degrees(-np.arcsin(R[2, 0]))
        p = np.array([f.CalcPoseInWorld(plant_context).translation() for f in feet])
        above = p[:, 2] - terrain.height_at(p[:, 0], p[:, 1])
        print(f"{t:5.3f}  {p_trunk[0]:.3f} {p_trunk[1]:+.3f}  {roll:+6.1f} {pitch:+6.1f}  "
              f"{float(memory.gait_mode):.0f}    "
              f"{float(memory.gait_diagonal):+.0f}   {float(memory.swing_phase):4.2f}   "
              + " ".join(f"{z:+.3f}" for z in above) + "  "
              + " ".join(f"{x:.2f}" for x in p[:, 0]) + "  "
              + str(np.round(memory.tau_feedforward, 0).astype(int).tolist()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
