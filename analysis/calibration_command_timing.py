"""Does the robot's command arrive before the touchdown it is logged at? A check on the twin.

    .venv/bin/python analysis/calibration_command_timing.py [--leads 0 0.03 0.06]

In the real logs, at the touchdown where a new command is recorded, the robot's velocity
estimate has already covered 16-25 % of the change (the surrogate's, whose commands switch
at that touchdown: 2 %). Here the calibrated surrogate (models/controller/aliengo_real.yaml)
runs the forward-speed transitions of `quadstep collect` (one repetition) with its commands
sent LEAD seconds before the touchdown at which they are logged (the dataset still records
them at that touchdown, as the robot's logs do), and the real robot's models score each.

Writes analysis/results/calibration_command_timing.md and .json.
"""

import argparse
import os
import sys
import time

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from quadstep.controller import calibration as cal  # noqa: E402
from quadstep.files import write_json_atomic, write_text_atomic  # noqa: E402

RESULTS = os.path.join(ROOT, "analysis", "results")


class LeadCommander(LeafSystem):
    """A schedule of commands, each logged from the first touchdown after its hold but sent
    to the robot `lead_s` before that touchdown (predicted from the last step's period).

    Output ports: `to_robot`, `logged`, `finished`. Input port: `touchdown_count`.
    """

    def __init__(self, commands, holds_s, lead_s, period_s=0.002):
        super().__init__()
        self._commands = np.asarray(commands, float).reshape(-1, 3)
        self._holds = np.asarray(holds_s, float).reshape(-1)
        self._lead = float(lead_s)
        self._count = self.DeclareVectorInputPort("touchdown_count", 1)
        # [logged index, its start, sent index, last touchdown, step period, count seen]
        self._state = self.DeclareDiscreteState(np.array([0.0, 0.0, 0.0, -1.0, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        ticket = {self.discrete_state_ticket(self._state)}
        self.DeclareVectorOutputPort("to_robot", 3, lambda c, o: self._out(c, o, 2),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("logged", 3, lambda c, o: self._out(c, o, 0),
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("finished", 1, self._finished, prerequisites_of_calc=ticket)

    def _update(self, context, discrete_state):
        logged, start, sent, last, period, seen = context.get_discrete_state(self._state).value()
        t = context.get_time()
        count = self._count.Eval(context)[0]
        k = int(logged)
        if count > seen:   # a touchdown
            if last >= 0:
                period = t - last
            last, seen = t, count
            if sent > logged:
                logged, start = sent, t
            elif k < len(self._holds) and t - start >= self._holds[k]:
                logged = sent = k + 1   # no early switch happened (no period yet)
                start = t
        elif (sent == logged and k < len(self._holds) and period > 0
              and t >= last + period - self._lead and t + self._lead - start >= self._holds[k]):
            sent = k + 1
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            [logged, start, sent, last, period, seen])

    def _out(self, context, output: BasicVector, field):
        k = int(context.get_discrete_state(self._state).value()[field])
        output.SetFromVector(self._commands[k] if k < len(self._commands) else np.zeros(3))

    def _finished(self, context, output: BasicVector):
        k = int(context.get_discrete_state(self._state).value()[0])
        output.SetFromVector([1.0 if k >= len(self._commands) else 0.0])


def run_episode(episode, scenario, lead_s):
    """evaluation/collect.py's RunEpisode with the LeadCommander."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from quadstep.diagram import AddRunLog
    from quadstep.evaluation.logging import RunLog, touchdown_records
    from quadstep.motion_models.touchdowns import samples_from_touchdowns
    from quadstep.scenario import OpenGroundScenario
    from quadstep.station import MakeRobotStation

    scenario = OpenGroundScenario(scenario)
    builder = DiagramBuilder()
    station = MakeRobotStation(scenario, seed=episode.seed)
    robot = builder.AddSystem(station.diagram)
    commander = builder.AddNamedSystem("commander", LeadCommander(
        episode.commands, episode.holds_s, lead_s, scenario.sensing.sensing_period_s))
    builder.Connect(robot.GetOutputPort("touchdown_count"),
                    commander.GetInputPort("touchdown_count"))
    builder.Connect(commander.GetOutputPort("to_robot"), robot.GetInputPort("velocity_command"))
    sink = AddRunLog(builder, robot, commander.GetOutputPort("logged"), scenario)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    commander_context = commander.GetMyContextFromRoot(context)
    simulator.Initialize()
    t_end = float(np.sum(episode.holds_s)) + 0.4 * len(episode.holds_s) + 2.0
    t = 0.0
    while t < t_end:
        t += 0.1
        simulator.AdvanceTo(t)
        if commander.GetOutputPort("finished").Eval(commander_context)[0] > 0.5:
            break
    records = touchdown_records(RunLog.from_sink(sink, context))
    samples, dropped = samples_from_touchdowns(records, run_id=episode.episode_id)
    return samples, dropped


def velocity_fraction_at_change(data):
    """Mean fraction of a >= 0.3 m/s change that v_com(t) has covered at the touchdown t
    where the new command is logged (the previous step's mean speed as the start)."""
    order, follows = cal._order(data)
    out = []
    for i in range(1, len(order)):
        k, p = order[i], order[i - 1]
        dv = data.v_ref[k, 0] - data.v_ref_prev[k, 0]
        if not follows[i - 1] or abs(dv) < 0.3 or abs(data.v_ref[p, 0] - data.v_ref_prev[p, 0]) > 1e-6:
            continue
        before = data.com_displacement_B[p, 0] / data.dt_s[p]
        out.append((data.v_com_B[k, 0] - before) / dv)
    return float(np.mean(out)) if out else float("nan"), len(out)


def main(argv=None):
    from quadstep.evaluation.collect import MakeProtocol
    from quadstep.motion_models.dataset import FootstepDataset, concatenate_samples, read_dataset
    from quadstep.motion_models.model_set import MotionModelSet
    from quadstep.motion_models.score import score
    from quadstep.scenario import LoadScenario, Scenario
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--leads", type=float, nargs="+", default=[0.0, 0.03, 0.06])
    args = parser.parse_args(argv)
    config = LoadScenario(os.path.join(ROOT, "models", "controller", "aliengo_real.yaml"),
                          "calibrated").controller
    episodes = [e for e in MakeProtocol(repetitions=1, mixed_episodes=0, stepwise_episodes=0)
                if e.kind == "transitions"]
    models = MotionModelSet.load(os.path.join(ROOT, "models", "motion", "aliengo_real"))
    train = read_dataset(os.path.join(ROOT, "data", "aliengo_real", "train"))
    result = {"episodes": [e.episode_id for e in episodes],
              "robot_2023_02_05": {"velocity_fraction_at_change": velocity_fraction_at_change(train)[0],
                                   "real_models": score(models, train)["rmse"]},
              "leads": {}}
    for lead in args.leads:
        start = time.perf_counter()
        parts, dropped = [], {}
        for e in episodes:
            samples, d = run_episode(e, Scenario(controller=config), lead)
            parts.append(samples)
            for reason, count in d.items():
                dropped[reason] = dropped.get(reason, 0) + count
        data = FootstepDataset(concatenate_samples(parts), {})
        fraction, n_changes = velocity_fraction_at_change(data)
        s = score(models, data)
        result["leads"][f"{lead:g}"] = {"samples": len(data), "dropped": dropped,
                                        "velocity_fraction_at_change": fraction,
                                        "changes": n_changes, "real_models": s["rmse"],
                                        "wall_s": time.perf_counter() - start}
        print(f"lead {lead:g} s: {len(data)} samples, v_com(t) covers {fraction:.2f} of the "
              f"change; real models CDM {s['rmse']['cdm']:.4f} FDM {s['rmse']['fdm']:.4f} "
              f"CVM {s['rmse']['cvm']:.4f} ({time.perf_counter() - start:.0f} s)", flush=True)
    write_json_atomic(os.path.join(RESULTS, "calibration_command_timing.json"), result)
    robot = result["robot_2023_02_05"]
    lines = ["# When does the robot get its command? (the calibrated twin, transitions)", "",
             "Produced by `.venv/bin/python analysis/calibration_command_timing.py --leads "
             + " ".join(f"{v:g}" for v in args.leads) + "`: the calibrated surrogate "
             "(models/controller/aliengo_real.yaml) on one repetition of `collect`'s forward-speed "
             f"transitions ({len(episodes)} episodes), each command sent LEAD s before the "
             "touchdown at which it is logged; scored by the real robot's models "
             "(models/motion/aliengo_real).", "",
             "| lead (s) | footsteps | v_com(t) covers of a >= 0.3 m/s change at its logged touchdown "
             "| CDM (m) | FDM (m) | CVM (m/s) |", "| --- | ---: | ---: | ---: | ---: | ---: |",
             f"| the robot, 2023-02-05 | {len(train)} | {robot['velocity_fraction_at_change']:.2f} | "
             f"{robot['real_models']['cdm']:.4f} | {robot['real_models']['fdm']:.4f} | "
             f"{robot['real_models']['cvm']:.4f} |"]
    for lead, r in result["leads"].items():
        lines.append(f"| {lead} | {r['samples']} | {r['velocity_fraction_at_change']:.2f} | "
                     f"{r['real_models']['cdm']:.4f} | {r['real_models']['fdm']:.4f} | "
                     f"{r['real_models']['cvm']:.4f} |")
    write_text_atomic(os.path.join(RESULTS, "calibration_command_timing.md"), "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
