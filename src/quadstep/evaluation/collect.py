"""`quadstep collect`: the data-collection protocol on the controller surrogate.

The protocol covers every behaviour that the planner will ask of the controller,
as the paper's authors did on the real robot (their published implementation's protocol):

- **steady**: each command held for a long run (steady trotting): every forward
  speed of the action set, lateral speeds and yaw rates alone and with forward speed;
- **transitions**: for every ordered pair (a, b) of the planner's forward speeds
  (up and down), hold a for a random 0.6-0.9 s, switch at a touchdown, hold b for
  0.6-0.9 s; repeated `--repetitions` times with a new order and seed each time;
- **mixed**: random sequences over combined forward, lateral and yaw-rate commands
  with the same random holds, so that the lateral and yaw models see transitions too;
- **stepwise**: a new random command at every touchdown, as a receding-horizon planner
  sends them (beyond the paper's protocol: its holds of 0.6-0.9 s never show the
  controller a command that changes at every step, which the planner does often).

Commands change only at full-stance touchdowns (the `ScheduleCommander` waits
for the stance detector's edge), so no sample sees a command change mid-swing;
the rule is still enforced when the samples are extracted (a step whose swing saw
two commands is dropped, see motion_models/touchdowns.py), as is the check that the
labelled swing diagonal is the pair of feet that moved.

Each episode is one simulation on open ground with its own seed, one task on a Dask
cluster (evaluation/cluster.py; by default an embedded one, a worker per core). A finished
episode is saved at once, by the command, under
`<out>.parts/`, with `protocol.json` (every setting that shapes the data, see
`CollectionProtocol`); an interrupted collection resumes where it stopped, only with
the same protocol, and the dataset is written (atomically) from all the episodes at
the end.
"""

import dataclasses as dc
import hashlib
import json
import os
import signal
import time
import typing

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from quadstep.drake_util import DeclareTouchdownTrigger
from quadstep.errors import Interrupted, RunFailed, UsageError

FORWARD_SPEEDS = tuple(round(0.1 * k, 1) for k in range(11))  # the paper's action set
LATERAL_SPEEDS = (-0.3, -0.2, -0.1, 0.1, 0.2, 0.3)
YAW_RATES = (-0.6, -0.4, -0.2, 0.2, 0.4, 0.6)
MIXED_FORWARD_SPEEDS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
MIXED_LATERAL_SPEEDS = (-0.1, 0.0, 0.1)
MIXED_YAW_RATES = (-0.2, 0.0, 0.2)
HOLD_RANGE_S = (0.6, 0.9)
STEADY_HOLD_S = 12.0
# Transitions per episode: episodes stay short so that the workers share the load.
TRANSITION_PAIRS_PER_EPISODE = 22
MIXED_SEGMENTS_PER_EPISODE = 60
STEPWISE_STEPS_PER_EPISODE = 60
# Records dropped before a fall (the steps that led to it are not normal trotting).
RECORDS_DROPPED_BEFORE_FALL = 3


@dc.dataclass
class Episode:
    """One simulation of the protocol: a schedule of (command, hold) segments."""
    episode_id: str
    kind: str  # "steady", "transitions" or "mixed"
    commands: np.ndarray  # (m, 3)
    holds_s: np.ndarray  # (m,)
    seed: int


def _holds(rng, m):
    return rng.uniform(*HOLD_RANGE_S, size=m)


def MakeProtocol(repetitions: int = 5, mixed_episodes: int = 30, seed: int = 0,
                 steady_hold_s: float = STEADY_HOLD_S,
                 stepwise_episodes: int = 24) -> typing.List[Episode]:
    """The whole protocol as a list of episodes (deterministic for a seed)."""
    episodes = []
    # Steady trotting: forward speeds, then lateral and yaw alone and with 0.5 m/s forward.
    steady = [(vx, 0.0, 0.0) for vx in FORWARD_SPEEDS[1:]]
    steady += [(vx, vy, 0.0) for vx in (0.0, 0.5) for vy in LATERAL_SPEEDS]
    steady += [(vx, 0.0, w) for vx in (0.0, 0.5) for w in YAW_RATES]
    for i, command in enumerate(steady):
        # Start from standing, reach the command, hold it.
        episodes.append(Episode(f"steady_{i:03d}", "steady", np.array([command]),
                                np.array([steady_hold_s]), seed=1000 + i))
    pairs = [(a, b) for a in FORWARD_SPEEDS for b in FORWARD_SPEEDS if a != b]
    for r in range(repetitions):
        rng = np.random.default_rng([seed, 1, r])
        order = rng.permutation(len(pairs))
        for j, start in enumerate(range(0, len(order), TRANSITION_PAIRS_PER_EPISODE)):
            chunk = [pairs[k] for k in order[start:start + TRANSITION_PAIRS_PER_EPISODE]]
            speeds = [speed for pair in chunk for speed in pair]
            commands = np.array([(vx, 0.0, 0.0) for vx in speeds])
            episodes.append(Episode(f"transitions_r{r}_{j:02d}", "transitions", commands,
                                    _holds(rng, len(commands)), seed=2000 + 100 * r + j))
    # The widened action set of the planner (PlannerConfig: lateral +-0.1 m/s, yaw +-0.2
    # rad/s): the models must know what the planner may ask for, not the controller's limits.
    combined = [(vx, vy, w) for vx in MIXED_FORWARD_SPEEDS
                for vy in MIXED_LATERAL_SPEEDS for w in MIXED_YAW_RATES]
    for e in range(mixed_episodes):
        rng = np.random.default_rng([seed, 2, e])
        picks = rng.integers(0, len(combined), size=MIXED_SEGMENTS_PER_EPISODE)
        commands = np.array([combined[k] for k in picks])
        episodes.append(Episode(f"mixed_{e:03d}", "mixed", commands,
                                _holds(rng, len(commands)), seed=3000 + e))
    # Stepwise: a hold of 0 s ends a segment at the next touchdown. Three in four episodes
    # use the paper's forward speeds, the others the widened set.
    for e in range(stepwise_episodes):
        rng = np.random.default_rng([seed, 3, e])
        if e % 4 == 3:
            picks = rng.integers(0, len(combined), size=STEPWISE_STEPS_PER_EPISODE)
            commands = np.array([combined[k] for k in picks])
        else:
            speeds = rng.choice(FORWARD_SPEEDS, size=STEPWISE_STEPS_PER_EPISODE)
            commands = np.stack([speeds, np.zeros_like(speeds), np.zeros_like(speeds)], axis=1)
        episodes.append(Episode(f"stepwise_{e:03d}", "stepwise", commands,
                                np.zeros(len(commands)), seed=4000 + e))
    return episodes


class ScheduleCommander(LeafSystem):
    """Plays a schedule of velocity commands, switching only at full-stance touchdowns.

    .. pydrake_system::

        name: schedule_commander
        input_ports:
        - touchdown_count
        output_ports:
        - velocity_command
        - finished

    A segment ends at the first touchdown after its hold time has passed; after the
    last segment the command is zero and ``finished`` is 1.

    Args:
        commands: (m, 3) the segments' commands (vx, vy, yaw_rate).
        holds_s: (m,) each segment's minimum duration.
        period_s: how often the touchdown count is looked at.
    """

    def __init__(self, commands, holds_s, period_s: float = 0.002):
        super().__init__()
        self._commands = np.asarray(commands, dtype=float).reshape(-1, 3)
        self._holds = np.asarray(holds_s, dtype=float).reshape(-1)
        # [segment index, segment start time (s)]
        self._memory = self.DeclareDiscreteState(np.array([0.0, 0.0]))
        # The first segment starts at t = 0, not at the count's first poll.
        DeclareTouchdownTrigger(self, period_s, self._next_touchdown, count_seen=0.0)
        ticket = {self.discrete_state_ticket(self._memory)}
        self.DeclareVectorOutputPort("velocity_command", 3, self._calc_command,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("finished", 1, self._calc_finished,
                                     prerequisites_of_calc=ticket)

    def _next_touchdown(self, context, discrete_state) -> bool:
        index, started = context.get_discrete_state(self._memory).value()
        t = context.get_time()
        k = int(index)
        if k < len(self._holds) and t - started >= self._holds[k]:
            index, started = k + 1, t
        discrete_state.get_mutable_vector(self._memory).SetFromVector([index, started])
        return True

    def _segment(self, context):
        return int(context.get_discrete_state(self._memory).value()[0])

    def _calc_command(self, context, output: BasicVector):
        k = self._segment(context)
        output.SetFromVector(self._commands[k] if k < len(self._commands) else np.zeros(3))

    def _calc_finished(self, context, output: BasicVector):
        output.SetFromVector([1.0 if self._segment(context) >= len(self._commands) else 0.0])


def RunEpisode(episode: Episode, scenario=None, standing_start: bool = False):
    """Simulates one episode on open ground; returns (samples, info). With
    `standing_start` the footstep from the first touchdown is a sample too (the episode
    starts standing: motion_models.touchdowns.samples_from_touchdowns)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from quadstep.diagram import AddRunLog
    from quadstep.evaluation.logging import RunLog, touchdown_records
    from quadstep.evaluation.metrics import fall_reason
    from quadstep.motion_models.touchdowns import samples_from_touchdowns
    from quadstep.scenario import OpenGroundScenario
    from quadstep.station import MakeRobotStation

    scenario = OpenGroundScenario(scenario)
    builder = DiagramBuilder()
    station = MakeRobotStation(scenario, seed=episode.seed)
    world = station.world
    robot = builder.AddSystem(station.diagram)
    commander = builder.AddNamedSystem("commander", ScheduleCommander(
        episode.commands, episode.holds_s, scenario.sensing.sensing_period_s))
    builder.Connect(robot.GetOutputPort("touchdown_count"),
                    commander.GetInputPort("touchdown_count"))
    builder.Connect(commander.GetOutputPort("velocity_command"),
                    robot.GetInputPort("velocity_command"))
    sink = AddRunLog(builder, robot, commander.GetOutputPort("velocity_command"), scenario)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    commander_context = commander.GetMyContextFromRoot(context)
    plant_context = world.plant.GetMyContextFromRoot(context)
    trunk = world.plant.GetBodyByName("trunk", world.robot)
    simulator.Initialize()
    # Enough time for every segment plus slack for the last touchdowns.
    t_end = float(np.sum(episode.holds_s)) + 0.4 * len(episode.holds_s) + 2.0
    fell, t, wall_start = None, 0.0, time.perf_counter()
    while t < t_end:
        t += 0.1
        simulator.AdvanceTo(t)
        X_WB = trunk.EvalPoseInWorld(plant_context)
        fell = fall_reason(X_WB.translation(), X_WB.rotation().matrix(), world.terrain)
        if fell or commander.GetOutputPort("finished").Eval(commander_context)[0] > 0.5:
            break
    wall_s = time.perf_counter() - wall_start
    records = touchdown_records(RunLog.from_sink(sink, context))
    if fell:
        records = records[:max(0, len(records) - RECORDS_DROPPED_BEFORE_FALL)]
    samples, dropped = samples_from_touchdowns(records, run_id=episode.episode_id,
                                               standing_start=standing_start)
    info = {"episode": episode.episode_id, "kind": episode.kind, "fell": fell,
            "sim_time_s": float(context.get_time()), "wall_time_s": wall_s,
            "samples": int(len(samples["time_s"])), "dropped": dropped}
    return samples, info


def CollectionProtocol(repetitions: int = 5, mixed_episodes: int = 30, seed: int = 0,
                       steady_hold_s: float = STEADY_HOLD_S,
                       stepwise_episodes: int = 24, scenario=None,
                       standing_start: bool = False) -> dict:
    """Every setting that shapes the collected samples, as plain values: the protocol's
    sizes and seed, its fixed speeds and holds, and the controller, sensing and plant
    that the episodes run, `scenario`'s (default: the defaults; `--limit` is not one: it
    takes a prefix of the episodes)."""
    from quadstep.scenario import ControllerConfig, PlantConfig, SensingConfig
    controller, sensing, plant = ((scenario.controller, scenario.sensing, scenario.plant)
                                  if scenario is not None else
                                  (ControllerConfig(), SensingConfig(), PlantConfig()))
    protocol = {
        "repetitions": repetitions, "mixed_episodes": mixed_episodes,
        "stepwise_episodes": stepwise_episodes, "steady_hold_s": float(steady_hold_s),
        "seed": seed, "hold_range_s": list(HOLD_RANGE_S), "forward_speeds": list(FORWARD_SPEEDS),
        "lateral_speeds": list(LATERAL_SPEEDS), "yaw_rates": list(YAW_RATES),
        "mixed_speeds": [list(MIXED_FORWARD_SPEEDS), list(MIXED_LATERAL_SPEEDS),
                         list(MIXED_YAW_RATES)],
        "episode_sizes": [TRANSITION_PAIRS_PER_EPISODE, MIXED_SEGMENTS_PER_EPISODE,
                          STEPWISE_STEPS_PER_EPISODE],
        "records_dropped_before_fall": RECORDS_DROPPED_BEFORE_FALL, "terrain": "open ground",
        "controller": dc.asdict(controller), "sensing": dc.asdict(sensing),
        "plant": dc.asdict(plant)}
    if standing_start:
        # Each episode starts standing: the footstep from its first touchdown is a sample
        # (only then in the protocol, so that the default protocol is what it was).
        protocol["standing_start_samples"] = True
    return json.loads(json.dumps(protocol))  # as it reads back from protocol.json


# The command-line flag of each protocol setting that has one (the others are the code's).
_PROTOCOL_FLAGS = {"repetitions": "--repetitions", "mixed_episodes": "--mixed-episodes",
                   "stepwise_episodes": "--stepwise-episodes", "steady_hold_s": "--steady-hold",
                   "seed": "--seed", "standing_start_samples": "--standing-start-samples"}
PROTOCOL_NAME = "protocol.json"


def _protocol_digest(protocol: dict) -> str:
    return hashlib.sha256(json.dumps(protocol, sort_keys=True).encode()).hexdigest()


def _protocol_differences(recorded: dict, asked: dict) -> typing.List[str]:
    """'--seed 0 there, 7 now', ... for every setting (flattened) that differs."""
    def flat(d, prefix=""):
        items = {}
        for key, value in d.items():
            if isinstance(value, dict):
                items.update(flat(value, f"{prefix}{key}."))
            else:
                items[prefix + key] = value
        return items
    there, now = flat(recorded), flat(asked)
    return [f"{_PROTOCOL_FLAGS.get(key, key)} {there.get(key, '(none)')} there, "
            f"{now.get(key, '(none)')} now"
            for key in sorted(set(there) | set(now)) if there.get(key) != now.get(key)]


def CheckParts(parts_dir: str, protocol: dict, out: str, make_parent: bool = False) -> None:
    """Before the work: UsageError naming every differing setting when the parts folder of
    a collection holds episodes of another protocol (or of none recorded). With
    `make_parent`, the folder that holds it may be missing (OpenParts makes it)."""
    from quadstep.files import check_output_folder, read_json_if_present
    where = f"--out {out}: the episodes in {parts_dir}"
    check_output_folder(parts_dir, f"--out {out}: its parts folder", make_parent=make_parent)
    recorded = read_json_if_present(os.path.join(parts_dir, PROTOCOL_NAME))
    if recorded is None:
        if os.path.isdir(parts_dir) and any(n.endswith(".npz") for n in os.listdir(parts_dir)):
            raise UsageError(f"{where} carry no record of their protocol; delete that folder "
                             f"or choose another --out")
        return
    differences = _protocol_differences(recorded, protocol)
    if differences:
        raise UsageError(f"{where} were collected with another protocol ("
                         + "; ".join(differences) + "): resume with the same settings, or "
                         "choose another --out")


def OpenParts(parts_dir: str, protocol: dict) -> None:
    """Makes the parts folder of a collection (after `CheckParts`), recording its protocol."""
    from quadstep.files import write_json_atomic
    if not os.path.isfile(os.path.join(parts_dir, PROTOCOL_NAME)):
        os.makedirs(parts_dir, exist_ok=True)
        write_json_atomic(os.path.join(parts_dir, PROTOCOL_NAME), protocol)


def _part_path(parts_dir, episode_id):
    return os.path.join(parts_dir, f"{episode_id}.npz")


def _run_episode(episode: Episode, sections=None, standing_start: bool = False):
    """A worker's task: an episode (its commands, holds and seed) and the controller,
    sensing and plant sections (plain dicts, the protocol's) in, its samples and info out."""
    scenario = None
    if sections is not None:
        from quadstep.scenario import ControllerConfig, PlantConfig, Scenario, SensingConfig
        scenario = Scenario(controller=ControllerConfig(**sections["controller"]),
                            sensing=SensingConfig(**sections["sensing"]),
                            plant=PlantConfig(**sections["plant"]))
    return RunEpisode(episode, scenario, standing_start)


def _save_part(parts_dir, protocol_digest, episode_id, samples, info):
    from quadstep.files import write_atomically
    info = dict(info, protocol_sha256=protocol_digest)  # each part carries its protocol

    def save(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, info=np.array(repr(info)),
                     **{k: np.asarray(v) for k, v in samples.items()})
    write_atomically(_part_path(parts_dir, episode_id), save)


def _load_part(path, protocol_digest):
    import ast
    with np.load(path, allow_pickle=False) as data:
        info = ast.literal_eval(str(data["info"]))
        samples = {k: data[k] for k in data.files if k != "info"}
    if info.get("protocol_sha256") != protocol_digest:
        raise UsageError(f"{path}: this episode was collected with another protocol than "
                         f"its folder's {PROTOCOL_NAME}; delete it to run it again")
    return samples, info


def Collect(out: str, cluster=None, repetitions: int = 5, mixed_episodes: int = 30,
            steady_hold_s: float = STEADY_HOLD_S, seed: int = 0, limit: int = None,
            stepwise_episodes: int = 24, force: bool = False, make_parent: bool = False,
            scenario=None, standing_start: bool = False):
    """Runs the protocol (resuming finished episodes of the same protocol), one task per
    episode on a Dask cluster (`cluster`, a ClusterOptions; default: the embedded one), and
    writes the dataset to `out`. The episodes run `scenario`'s controller, sensing and
    plant on open ground (default: the defaults; e.g. a `quadstep calibrate` output).

    Before any episode runs, UsageError (exit 2) when `out` cannot be written, when it
    holds a dataset and `force` is not set (or anything else), or when `out`.parts holds
    episodes of another protocol.
    """
    from tqdm import tqdm

    from quadstep.evaluation.cluster import ClusterOptions, Crashed, RunTasks, SweepClient
    from quadstep.files import Output, check_output_folder, write_outputs
    from quadstep.motion_models.dataset import (check_dataset_output, concatenate_samples,
                                                write_dataset)
    from quadstep.motion_models.touchdowns import drop_mismatched_diagonals

    cluster = cluster or ClusterOptions()
    protocol = CollectionProtocol(repetitions, mixed_episodes, seed, steady_hold_s,
                                  stepwise_episodes, scenario, standing_start)
    sections = {k: protocol[k] for k in ("controller", "sensing", "plant")}
    digest = _protocol_digest(protocol)
    episodes = MakeProtocol(repetitions, mixed_episodes, seed, steady_hold_s, stepwise_episodes)
    if limit is not None:
        episodes = episodes[:limit]
    parts_dir = os.path.abspath(out).rstrip("/") + ".parts"
    check_output_folder(out, "--out", replaced=True, make_parent=make_parent)
    CheckParts(parts_dir, protocol, out, make_parent)  # another protocol's parts: refused first
    check_dataset_output(out, "--out", force=force, make_parent=make_parent)
    todo = [e for e in episodes if not os.path.exists(_part_path(parts_dir, e.episode_id))]
    print(f"collect: {len(episodes)} episodes, {len(episodes) - len(todo)} already done "
          f"(in {parts_dir}), {len(todo)} to run")
    wall_start = time.perf_counter()
    crashed = []
    try:
        if todo:
            # Each finished episode is saved here, as it comes: its worker may be on
            # another machine.
            with SweepClient(cluster, len(todo)) as client, \
                    tqdm(total=len(todo), desc="episodes", unit="ep") as bar:
                # Only once every check has passed and the cluster answers.
                OpenParts(parts_dir, protocol)
                for index, result in RunTasks(client, _run_episode,
                                              [(i, (e, sections, standing_start))
                                               for i, e in enumerate(todo)]):
                    if isinstance(result, Crashed):
                        crashed.append(f"{todo[index].episode_id} ({result.reason})")
                    else:
                        _save_part(parts_dir, digest, todo[index].episode_id, *result)
                    bar.update()
    except KeyboardInterrupt as e:
        raise Interrupted(getattr(e, "signum", signal.SIGINT),
                          f"the finished episodes are kept in {parts_dir}; rerun the same "
                          f"command to resume") from None
    if crashed:
        raise RunFailed(f"{len(crashed)} episode{'s' * (len(crashed) > 1)} never finished: "
                        f"{'; '.join(crashed)}; the finished episodes are kept in {parts_dir}: "
                        f"rerun the same command to run the others again")
    wall_s = time.perf_counter() - wall_start
    parts, infos = [], []
    for e in episodes:
        samples, info = _load_part(_part_path(parts_dir, e.episode_id), digest)
        parts.append(samples)
        infos.append(info)
    # Parts written before a drop rule existed get it here (the rule is idempotent).
    samples, late_mismatches = drop_mismatched_diagonals(concatenate_samples(parts))
    dropped = {}
    for info in infos:
        for reason, count in info["dropped"].items():
            dropped[reason] = dropped.get(reason, 0) + count
    dropped["swing_diagonal_mismatch"] = dropped.get("swing_diagonal_mismatch", 0) + late_mismatches
    settings = {k: v for k, v in protocol.items() if k not in ("controller", "sensing", "plant")}
    meta = {
        "source": {"kind": "quadstep collect",
                   "protocol": dict(settings, episodes=len(episodes),
                                    protocol_sha256=digest),
                   "terrain": "open ground"},
        "controller": {"id": "quadstep-surrogate", "config": protocol["controller"],
                       "sensing": protocol["sensing"], "plant": protocol["plant"]},
        "dropped": dropped,
        "falls": [i["episode"] for i in infos if i["fell"]],
        "sim_time_s": float(sum(i["sim_time_s"] for i in infos)),
        "collection_wall_time_s_this_run": wall_s,
    }
    write_outputs([Output("--out", out, lambda path: write_dataset(path, samples, meta),
                          note=f"every episode is also kept in {parts_dir}")])
    n = len(samples["time_s"])
    print(f"collect: wrote {out}: {n} samples from {len(episodes)} episodes "
          f"({meta['sim_time_s']:.0f} s simulated; this run {wall_s:.0f} s wall); dropped "
          + ", ".join(f"{k} {v}" for k, v in dropped.items())
          + (f"; falls in {meta['falls']}" if meta["falls"] else "; no falls"))
    return n, meta


DEFAULT_OUT = os.path.join("out", "dataset")


def add_arguments(parser):
    parser.add_argument("--out", default=None, metavar="DIR",
                        help=f"dataset folder to write (default: {DEFAULT_OUT}, in the "
                             f"working directory); finished episodes are kept in DIR.parts")
    parser.add_argument("--force", action="store_true",
                        help="replace the dataset already in --out (e.g. the committed "
                             "data/surrogate)")
    from quadstep.evaluation.cluster import add_cluster_arguments
    add_cluster_arguments(parser)
    parser.add_argument("--repetitions", type=int, default=5,
                        help="repetitions of the forward-speed transitions (default: 5)")
    parser.add_argument("--mixed-episodes", type=int, default=30,
                        help="episodes of random combined forward/lateral/yaw commands (default: 30)")
    parser.add_argument("--stepwise-episodes", type=int, default=24,
                        help="episodes with a new random command at every touchdown (default: 24)")
    parser.add_argument("--standing-start-samples", action="store_true",
                        help="also keep each episode's footstep from its first touchdown, its "
                             "previous CoM velocity the standing robot's (zero); recorded in the "
                             "protocol (default: off, as the committed data)")
    parser.add_argument("--steady-hold", type=float, default=STEADY_HOLD_S, metavar="S",
                        help=f"seconds each steady command is held (default: {STEADY_HOLD_S})")
    parser.add_argument("--seed", type=int, default=0, help="protocol seed (default: 0)")
    parser.add_argument("--limit", type=int, default=None, metavar="E",
                        help="run only the first E episodes (for a quick look; default: all)")
    parser.add_argument("--scenario-file", default=None, metavar="F",
                        help="run the controller, sensing and plant sections of a scenario in "
                             "this file, e.g. `quadstep calibrate`'s output (default: the "
                             "defaults); the terrain is open ground either way")
    parser.add_argument("--scenario", default=None, metavar="NAME",
                        help="that scenario's name (with --scenario-file; default: calibrated)")


def run(args):
    from quadstep.evaluation.cluster import cluster_options
    cluster = cluster_options(args)
    if min(args.repetitions, args.mixed_episodes, args.stepwise_episodes) < 0:
        raise UsageError("--repetitions, --mixed-episodes and --stepwise-episodes must be "
                         "non-negative")
    if not args.steady_hold > 0:
        raise UsageError(f"--steady-hold must be positive, got {args.steady_hold}")
    if args.limit is not None and args.limit < 1:
        raise UsageError(f"--limit must be at least 1, got {args.limit}")
    scenario = None
    if args.scenario is not None and args.scenario_file is None:
        raise UsageError("--scenario needs --scenario-file")
    if args.scenario_file is not None:
        from quadstep.scenario import LoadScenario
        scenario = LoadScenario(args.scenario_file, args.scenario or "calibrated")
    Collect(args.out or DEFAULT_OUT, cluster, args.repetitions, args.mixed_episodes,
            args.steady_hold, args.seed, args.limit, args.stepwise_episodes, force=args.force,
            make_parent=args.out is None, scenario=scenario,
            standing_start=args.standing_start_samples)
    return 0
