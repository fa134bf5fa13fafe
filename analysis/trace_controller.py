"""One closed-loop run's controller surrogate, tick by tick over a time window: the trunk's
position, roll and pitch, each foot's height above the terrain and x, the gait's state, the
integrated position reference's lead over the trunk (the controller's hidden state) and the
feed-forward joint torques. How the stair-descent falls were traced (analysis/README.md).

    .venv/bin/python analysis/trace_controller.py --scenario-file DUMP/tuning_7.yaml \
        --scenario tuning_7 --from 2.85 --to 3.05

`--forces` also prints, at every controller tick in the window, the stance force
distribution's inputs and output: which feet it served, the wrench it was asked for (force,
then moment about the CoM, world frame), the moment the forces it returned make, and the
forces (the tick's compiled stance step then runs as plain Python, with the same compiled
force distribution inside, so the trace is the same run). `--controller-set YAML` overrides
ControllerConfig fields, e.g. "{force_distribution_friction_cone: false}" for the clipped
distribution the stair-descent falls were traced with; `--models DIR` plans with another model
set (the falls' trace: DIR = `git show 8f7d455:models/motion/surrogate/...`, the models of the
time, each file into DIR).

DUMP: `quadstep benchmark --terrains 30 --first-seed 0 --tag tuning --dump DUMP ...` writes
the tuning terrains as scenario files.
"""

import argparse
import sys

import numpy as np


def controller_surrogate(diagram):
    """The ControllerSurrogate inside a traversal diagram (searched through its subdiagrams)."""
    from quadstep.controller.surrogate import ControllerSurrogate

    def systems(d):
        for system in d.GetSystems():
            yield system
            if hasattr(system, "GetSystems"):
                yield from systems(system)
    return next(s for s in systems(diagram) if isinstance(s, ControllerSurrogate))


def start_trace(traversal):
    """An initialized Simulator of a traversal (MakeTraversalDiagram) and what a trace reads
    at every step: (simulator, context, plant, terrain, plant_context, controller_context,
    trunk body, foot frames in FOOT_FRAME_NAMES order)."""
    from pydrake.systems.analysis import Simulator

    from quadstep.aliengo import FOOT_FRAME_NAMES
    controller = controller_surrogate(traversal.diagram)
    simulator = Simulator(traversal.diagram)
    context = simulator.get_mutable_context()
    simulator.Initialize()
    plant, robot = traversal.world.plant, traversal.world.robot
    feet = [plant.GetFrameByName(name, robot) for name in FOOT_FRAME_NAMES]
    return (simulator, context, plant, traversal.world.terrain,
            plant.GetMyContextFromRoot(context), controller.GetMyContextFromRoot(context),
            plant.GetBodyByName("trunk", robot), feet)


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
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="the planner's model set (default: the surrogate's)")
    parser.add_argument("--forces", action="store_true",
                        help="print the stance force distribution at every tick in the window")
    parser.add_argument("--controller-set", default=None, metavar="YAML",
                        help="ControllerConfig overrides, as a scenario's controller: block")
    args = parser.parse_args(argv)
    if not args.end > args.start >= 0.0 or args.every <= 0.0:
        parser.error("need 0 <= --from < --to and --every > 0")
    overrides = {}
    if args.controller_set:
        import yaml
        overrides = yaml.safe_load(args.controller_set)
        if not isinstance(overrides, dict):
            parser.error("--controller-set must be a YAML mapping")
    if args.forces:
        _trace_force_distribution(args.start, args.end)

    from quadstep.controller.trot import TrotMemory
    from quadstep.diagram import MakeTraversalDiagram
    from quadstep.evaluation.runs import PerturbedStart
    from quadstep.scenario import LoadScenario
    scenario = PerturbedStart(LoadScenario(args.scenario_file, args.scenario), args.seed)
    for key, value in overrides.items():
        if not hasattr(scenario.controller, key):
            parser.error(f"--controller-set: ControllerConfig has no field {key!r}")
        setattr(scenario.controller, key, value)
    traversal = MakeTraversalDiagram(scenario, planner="astar", horizon=scenario.planner.horizon,
                                     map_source=args.map, models=args.models, blind_speed=0.5,
                                     seed=args.seed, meshcat=None)

    (simulator, context, plant, terrain, plant_context, controller_context, trunk,
     feet) = start_trace(traversal)
    print("time   trunk x, y       roll  pitch  gait swing phase  feet above ground (FL FR RL RR)  feet x"
          "                      p_ref - p (x, y)  tau feed-forward (N m, FL FR RL RR x 3)")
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
              + f"{float(memory.p_ref_xy[0] - p_trunk[0]):+.3f} "
              + f"{float(memory.p_ref_xy[1] - p_trunk[1]):+.3f}  "
              + str(np.round(memory.tau_feedforward, 0).astype(int).tolist()))
    return 0


def _trace_force_distribution(start_s, end_s):
    """Prints the stance force distribution's calls between start_s and end_s (simulated)."""
    import quadstep.controller.trot as trot
    clock = {"t": -1.0}
    tick = trot.TrotController.tick

    def timed_tick(self, memory, time_s, *rest):
        clock["t"] = float(time_s)
        return tick(self, memory, time_s, *rest)

    kernel = trot.distribute_forces_kernel

    def traced_kernel(r_feet_W, in_stance, wrench_W, *rest):
        forces = kernel(r_feet_W, in_stance, wrench_W, *rest)
        if start_s - 1e-9 <= clock["t"] <= end_s + 1e-9:
            made = np.cross(r_feet_W, forces).sum(axis=0)
            print(f"  {clock['t']:5.3f} forces: stance {in_stance.astype(int).tolist()}  asked "
                  f"F {np.round(wrench_W[:3], 1).tolist()} M {np.round(wrench_W[3:], 1).tolist()}"
                  f"  made M {np.round(made, 1).tolist()}  f_W {np.round(forces, 1).tolist()}")
        return forces

    trot.TrotController.tick = timed_tick
    trot.distribute_forces_kernel = traced_kernel
    trot._stance_and_outputs = trot._stance_and_outputs.py_func


if __name__ == "__main__":
    sys.exit(main())
