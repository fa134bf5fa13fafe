"""What the next footstep's sideways error follows: the trunk's tilt, not the controller's lead.

    .venv/bin/python analysis/tilt_and_lead.py --terrains 30 [--logs LOGS]

Closed-loop runs of the benchmark's tuning seeds (A*, PlannerConfig's defaults, the
ground-truth map, the model set given, `--attitude off` by default: the predictions of the
velocity-only models) are stepped replan by replan, reading at each replan what the planner
cannot see, the controller surrogate's integrated position reference minus the trunk
(p_ref - p, its "lead"), beside what it can: the trunk's roll, an observable proxy of the
lead (the integrated command minus the displacement, held within 0.10 m like the
surrogate's), and the heights under the feet and the predicted footholds. For each executed
first footstep, the CoM's error (the next replan's CoM minus the plan's first pose, along
and across the heading) is set against each: correlations, the error by roll, and the error
by how far apart the feet's levels are. With `--logs LOGS` (the real Aliengo's raw footstep
logs, ../data/README.md), the same question on the real robot's flat ground: does the roll
at a touchdown predict the next sideways displacement there? Prints its tables; writes
analysis/results/<name>.md unless --no-write.
"""

import argparse
import glob
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))
sys.path.insert(0, os.path.join(ROOT, "analysis"))

from quadstep.evaluation.cluster import FinishedResults  # noqa: E402

LEAD_LIMIT_M = 0.10     # the proxy's hold, as the surrogate's position_error_limit_m
ROLL_BINS_DEG = (-90.0, -0.75, -0.25, 0.25, 0.75, 90.0)


def trace(scenario_text, name, attitude, models):
    """One run's replans: plain values (see the module docstring)."""
    import dataclasses as dc

    from quadstep.controller.trot import TrotMemory
    from quadstep.diagram import MakeTraversalDiagram
    from quadstep.evaluation import metrics
    from quadstep.evaluation.runs import CHECK_PERIOD_S, PerturbedStart
    from quadstep.interfaces import tilt_of_rotation
    from quadstep.scenario import LoadScenarioFromString
    scenario = PerturbedStart(LoadScenarioFromString(scenario_text, name), 0)
    scenario = dc.replace(scenario, planner=dc.replace(scenario.planner,
                                                       attitude_correction=attitude))
    traversal = MakeTraversalDiagram(scenario, planner="astar", horizon=scenario.planner.horizon,
                                     map_source="truth", models=models, blind_speed=0.5, seed=0,
                                     meshcat=None)

    from trace_controller import start_trace
    (simulator, context, plant, terrain, plant_context, controller_context, trunk,
     feet) = start_trace(traversal)
    planner_context = traversal.planner.GetMyContextFromRoot(context)
    plan_port = traversal.planner.GetOutputPort("plan")
    goal = np.array([scenario.goal.x, scenario.goal.y])
    rows, last, t = [], -1, 0.0
    while t < scenario.time_limit - 1e-9:
        t = min(scenario.time_limit, t + CHECK_PERIOD_S)
        simulator.AdvanceTo(t)
        X = trunk.EvalPoseInWorld(plant_context)
        p, R = X.translation(), X.rotation().matrix()
        plan = plan_port.Eval(planner_context)
        if plan.replan_index > last:
            last = plan.replan_index
            memory = TrotMemory(np.array(controller_context.get_discrete_state(0).get_value()))
            feet_W = np.array([f.CalcPoseInWorld(plant_context).translation() for f in feet])
            feet_z = terrain.height_at(feet_W[:, 0], feet_W[:, 1])
            row = {"t": float(plan.time_s), "p": p[:2].tolist(),
                   "yaw": float(np.arctan2(R[1, 0], R[0, 0])),
                   "roll": float(tilt_of_rotation(R)[0]),
                   "lead": (np.asarray(memory.p_ref_xy, float) - p[:2]).tolist(),
                   "depth": int(plan.depth), "command": None, "predicted": None, "levels": None}
            if plan.depth:
                footholds = np.asarray(plan.footholds_W[0], float)
                z = np.r_[feet_z, terrain.height_at(footholds[:, 0], footholds[:, 1])]
                z = z[np.isfinite(z) & (z > -0.5)]       # not a gap's bottom
                row.update(command=np.asarray(plan.commands[0], float).tolist(),
                           predicted=np.asarray(plan.com_poses_W[0][:2], float).tolist(),
                           levels=float(np.ptp(z)) if len(z) else 0.0)
            rows.append(row)
        if metrics.fall_reason(p, R, terrain) is not None:
            break
        if np.linalg.norm(p[:2] - goal) <= scenario.goal_tolerance or plan.status == "no_progress":
            break
    return {"name": name, "rows": rows}


def footsteps(runs):
    """(error (n, 2) along/across, lead (n, 2), proxy (n, 2), roll (n,), levels (n,)) of
    every executed first footstep, in the heading frame of its replan."""
    out = {k: [] for k in ("error", "lead", "proxy", "roll", "levels")}
    for run in runs:
        proxy = np.zeros(2)
        rows = run["rows"]
        for a, b in zip(rows, rows[1:]):
            c, s = np.cos(a["yaw"]), np.sin(a["yaw"])
            to_heading = np.array([[c, s], [-s, c]])
            if a["depth"] and b["t"] - a["t"] < 0.5:
                out["error"].append(to_heading @ (np.array(b["p"]) - np.array(a["predicted"])))
                out["lead"].append(to_heading @ np.array(a["lead"]))
                out["proxy"].append(to_heading @ proxy)
                out["roll"].append(a["roll"])
                out["levels"].append(a["levels"])
            if a["command"] is not None:
                command_W = to_heading.T @ np.array(a["command"][:2])
                moved = np.array(b["p"]) - np.array(a["p"])
                proxy = np.clip(proxy + command_W * (b["t"] - a["t"]) - moved,
                                -LEAD_LIMIT_M, LEAD_LIMIT_M)
            else:
                proxy = np.zeros(2)
    return tuple(np.array(out[k], float) for k in ("error", "lead", "proxy", "roll", "levels"))


def _corr(a, b):
    return float(np.corrcoef(a, b)[0, 1])


def _rmse(e):
    return float(np.sqrt(np.mean(np.square(e)))) if len(e) else float("nan")


def closed_loop_tables(runs) -> str:
    error, lead, proxy, roll, levels = footsteps(runs)
    lines = [f"{len(error)} executed first footsteps.", "",
             "| the CoM's error against | along | across |", "| --- | --- | --- |",
             f"| the controller's lead (p_ref - p), correlation | {_corr(lead[:, 0], error[:, 0]):+.2f} "
             f"| {_corr(lead[:, 1], error[:, 1]):+.2f} |",
             f"| the lead's observable proxy, correlation | {_corr(proxy[:, 0], error[:, 0]):+.2f} "
             f"| {_corr(proxy[:, 1], error[:, 1]):+.2f} |",
             f"| the proxy against the lead itself, correlation | {_corr(proxy[:, 0], lead[:, 0]):+.2f} "
             f"| {_corr(proxy[:, 1], lead[:, 1]):+.2f} |",
             f"| the trunk's roll, correlation | {_corr(roll, error[:, 0]):+.2f} "
             f"| {_corr(roll, error[:, 1]):+.2f} |", "",
             "| roll at the replan (deg) | footsteps | mean error across (m) | its spread (m) |",
             "| --- | --- | --- | --- |"]
    roll_deg = np.degrees(roll)
    for lo, hi in zip(ROLL_BINS_DEG[:-1], ROLL_BINS_DEG[1:]):
        k = (roll_deg >= lo) & (roll_deg < hi)
        if k.any():
            lines.append(f"| {lo:g} to {hi:g} | {k.sum()} | {error[k, 1].mean():+.4f} | "
                         f"{error[k, 1].std():.4f} |")
    lines += ["", "| the feet's and footholds' levels span (m) | footsteps | error across RMSE (m) "
              "| error along RMSE (m) |", "| --- | --- | --- | --- |"]
    for lo, hi in ((0.0, 0.01), (0.01, 0.05), (0.05, 0.10), (0.10, 1.0)):
        k = (levels >= lo) & (levels < hi)
        lines.append(f"| {lo:g}-{hi:g} | {k.sum()} | {_rmse(error[k, 1]):.4f} | "
                     f"{_rmse(error[k, 0]):.4f} |")
    return "\n".join(lines) + "\n"


def real_logs_table(logs) -> str:
    """Per log file: does the roll at a touchdown predict the next sideways displacement?"""
    lines = ["| log | footsteps | residual dy sd without / with roll (m) | roll coefficient "
             "(m/rad) | roll spread (deg) | corr(roll, residual) |",
             "| --- | --- | --- | --- | --- | --- |"]
    files = sorted(glob.glob(os.path.join(logs, "*.csv")))
    if not files:
        raise SystemExit(f"error: --logs {logs}: no .csv files there")
    for path in files:
        with open(path) as f:
            rows = [line.strip().split(",") for line in f]
        rows = [r for r in rows if len(r) == 48]
        t = np.array([float(r[0]) for r in rows])
        p = np.array([[float(x) for x in r[16:18]] for r in rows])
        v = np.array([[float(x) for x in r[19:21]] for r in rows])
        rpy = np.array([[float(x) for x in r[43:46]] for r in rows])
        command = np.array([float(r[1]) for r in rows])
        X, y = [], []
        for k in range(1, len(rows) - 1):
            if t[k + 1] - t[k] > 0.4 or t[k] - t[k - 1] > 0.4:
                continue                               # a session break
            if abs(rpy[k + 1, 2] - rpy[k, 2]) > 0.05:
                continue                               # turning on the spot
            c, s = np.cos(rpy[k, 2]), np.sin(rpy[k, 2])
            d = p[k + 1] - p[k]
            diagonal = 0.0 if rows[k + 1][46] == "True" else 1.0
            X.append([1.0, diagonal, v[k, 1], command[k], rpy[k, 0]])
            y.append(-s * d[0] + c * d[1])
        X, y = np.array(X), np.array(y)
        base = X[:, :4]
        residual = y - base @ np.linalg.lstsq(base, y, rcond=None)[0]
        coef = np.linalg.lstsq(X, y, rcond=None)[0]
        with_roll = y - X @ coef
        lines.append(f"| {os.path.basename(path)} | {len(y)} | {residual.std():.4f} / "
                     f"{with_roll.std():.4f} | {coef[4]:+.3f} | {np.degrees(X[:, 4].std()):.2f} | "
                     f"{_corr(X[:, 4], residual):+.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--terrains", type=int, default=30)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--models", default=None, metavar="DIR")
    parser.add_argument("--attitude", choices=("on", "off"), default="off",
                        help="the planner's attitude correction in the runs (default off: the "
                             "velocity-only models' predictions)")
    parser.add_argument("--logs", default=None, metavar="LOGS",
                        help="the real Aliengo's raw footstep logs (a folder of .csv files)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--name", default="tilt_and_lead")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(argv)
    from quadstep.evaluation.terrain_suite import LoadTerrainDistribution, TerrainSuite
    from quadstep.files import check_output_file, write_text_atomic
    from quadstep.scenario import DumpScenario
    out_md = os.path.join(ROOT, "analysis", "results", f"{args.name}.md")
    if not args.no_write:
        check_output_file(out_md)
    if args.logs and not os.path.isdir(args.logs):
        print(f"error: --logs {args.logs}: no such folder", file=sys.stderr)
        return 2
    distribution = LoadTerrainDistribution()
    terrains = TerrainSuite(distribution, range(args.first_seed, args.first_seed + args.terrains),
                            "tuning", distribution_folder=os.path.join(ROOT, "scenarios"))
    tasks = [(i, (DumpScenario(t.scenario, t.name, ""), t.name, args.attitude == "on",
                  args.models)) for i, t in enumerate(terrains)]
    runs = FinishedResults(trace, tasks, args.workers)
    command = (f"`.venv/bin/python analysis/tilt_and_lead.py --terrains {args.terrains}"
               + (f" --first-seed {args.first_seed}" if args.first_seed else "")
               + (f" --models {args.models}" if args.models else "")
               + (f" --attitude {args.attitude}" if args.attitude != "off" else "")
               + (" --logs LOGS" if args.logs else "") + "`")
    text = (f"# What the next footstep's sideways error follows\n\nProduced by {command}: "
            f"tuning seeds {args.first_seed}-{args.first_seed + args.terrains - 1}, A* with "
            f"PlannerConfig's defaults, the ground-truth map, the planner's attitude correction "
            f"{args.attitude}.\n\n" + closed_loop_tables(runs))
    if args.logs:
        text += ("\nThe real Aliengo's flat ground (LOGS: the raw footstep logs; the next "
                 "sideways displacement regressed on a constant, the diagonal, vy and the "
                 "command, then with the roll too):\n\n" + real_logs_table(args.logs))
    print(text)
    if not args.no_write:
        write_text_atomic(out_md, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
