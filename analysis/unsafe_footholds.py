"""Where and why the closed loop's unsafe footholds happen: every swing foot of every run,
its predicted foothold against where it touched down, on the benchmark's tuning seeds.

    .venv/bin/python analysis/unsafe_footholds.py --terrains 30 --maps truth camera
    .venv/bin/python analysis/unsafe_footholds.py --planner-set "{unsafe_risk_weight: 0}" --name X

For each replan whose first footstep was executed (the same diagonal swung): the swing
pair's predicted footholds, the executed ones, the error along and across the heading, the
planner's costmap distance to unsafe at the prediction, the level change under each foot
(terrain at the executed foothold against the foot's lift-off height), the first command
and the CoM's forward speed when it was planned. Each ground-truth unsafe touchdown gets a
kind from the terrain around it: in a gap, at the foot of a rising edge, on the brink of a
falling edge (gap or step down). Writes analysis/results/<name>.md and .json.
"""

import argparse
import dataclasses as dc
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from quadstep.evaluation.cluster import FinishedResults  # noqa: E402

PROBE_M = 0.03  # how far around an unsafe touchdown the terrain is read for its kind


def edge_kind(terrain, x, y):
    """What makes a ground-truth unsafe touchdown at (x, y) unsafe: 'in a gap', 'below a rising edge', 'brink of a gap', 'brink of a
    step down', 'off the walkway'."""
    from quadstep.terrain import PIT_TOP_Z
    z = float(terrain.height_at(x, y))
    if not np.isfinite(z):
        return "off the walkway"
    if z <= PIT_TOP_Z + 1e-9:
        return "in a gap"
    angles = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    around = terrain.height_at(x + PROBE_M * np.cos(angles), y + PROBE_M * np.sin(angles))
    around = np.where(np.isfinite(around), around, PIT_TOP_Z)
    if np.max(around) >= z + 0.03 - 1e-9:
        return "below a rising edge"
    if np.min(around) <= PIT_TOP_Z + 1e-9:
        return "brink of a gap"
    return "brink of a step down"


def truth_clearance(terrain, x, y, reach=0.12, step=0.01):
    """Distance (m) from (x, y) to the nearest ground-truth unsafe point on a 1 cm grid
    within `reach` (reach when there is none)."""
    offsets = np.arange(-reach, reach + step / 2, step)
    dx, dy = np.meshgrid(offsets, offsets, indexing="ij")
    unsafe = terrain.is_unsafe_foothold(x + dx, y + dy)
    distance = np.hypot(dx, dy)
    return float(np.min(np.where(unsafe, distance, reach))) if unsafe.any() else reach


def with_planner_set(scenario, planner_set):
    """`scenario` with the PlannerConfig fields of the YAML mapping `planner_set` over its
    own (None or empty: as it is)."""
    if not planner_set:
        return scenario
    from pydrake.common.yaml import yaml_load_typed

    from quadstep.scenario import PlannerConfig
    return dc.replace(scenario, planner=yaml_load_typed(
        schema=PlannerConfig, data=planner_set, defaults=scenario.planner,
        allow_yaml_with_no_schema=False))


def add_suite_arguments(parser, terrains: int, maps) -> None:
    """The flags of a sweep over the benchmark's tuning seeds: the distribution, how many
    terrains from which seed, the maps, planner settings over the terrains' own, workers."""
    parser.add_argument("--distribution", default=None, metavar="FILE",
                        help="terrain distribution YAML (default: the packaged "
                             "scenarios/random_terrain.yaml)")
    parser.add_argument("--terrains", type=int, default=terrains)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--maps", nargs="+", default=list(maps), choices=["truth", "camera"])
    parser.add_argument("--planner-set", default=None, metavar="YAML",
                        help="planner settings over the terrains' own, e.g. "
                             "\"{expansion_budget: 0}\"")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)


def tuning_terrains(args):
    """The TerrainSuite of `add_suite_arguments`' flags, named tuning_<seed> (UsageError for
    a bad distribution file)."""
    from quadstep.evaluation.terrain_suite import LoadTerrainDistribution, TerrainSuite
    distribution = LoadTerrainDistribution(args.distribution)
    folder = (os.path.dirname(os.path.abspath(args.distribution)) if args.distribution
              else os.path.join(ROOT, "scenarios"))
    return TerrainSuite(distribution, range(args.first_seed, args.first_seed + args.terrains),
                        "tuning", distribution_folder=folder)


def one_run(scenario_text, name, map_source, planner_set, models):
    """One run's result and its swing-foot rows (plain values only)."""
    from quadstep.evaluation.runs import RunTraversal
    from quadstep.motion_models.dataset import DIAGONAL_FEET
    from quadstep.scenario import LoadScenarioFromString
    scenario = with_planner_set(LoadScenarioFromString(scenario_text, name), planner_set)
    outcome = RunTraversal(scenario, name, map_source=map_source, seed=0, keep_plans=True,
                           models=models)
    terrain = outcome.traversal.world.terrain
    records = outcome.records
    times = np.array([r.time_s for r in records])
    rows = []
    for plan, costmap in zip(outcome.plans, outcome.costmaps):
        if plan.depth == 0:
            continue
        k = int(np.searchsorted(times, plan.time_s + 0.05))
        if k >= len(records) or k == 0:
            continue
        record, before = records[k], records[k - 1]
        if record.swing_diagonal != plan.swing_diagonals[0]:
            continue
        pair = list(DIAGONAL_FEET[record.swing_diagonal])
        feet_W = record.p_com_W + (record.R_WB @ record.feet_rel_B.T).T
        lift_W = before.p_com_W + (before.R_WB @ before.feet_rel_B.T).T
        c, s = np.cos(before.yaw), np.sin(before.yaw)
        com_error = record.p_com_W[:2] - np.asarray(plan.com_poses_W[0][:2], dtype=float)
        roll = float(np.arctan2(before.R_WB[2, 1], before.R_WB[2, 2]))
        lift_z = terrain.height_at(lift_W[:, 0], lift_W[:, 1])  # the ground each foot left
        for j, foot in enumerate(pair):
            predicted = np.asarray(plan.footholds_W[0][j], dtype=float)
            executed = feet_W[foot, :2]
            error = executed - predicted
            z_exec = float(terrain.height_at(*executed))
            z_pred = float(terrain.height_at(*predicted))
            unsafe = bool(terrain.is_unsafe_foothold(executed[0], executed[1]))
            predicted_distance = map_height = None
            if costmap is not None:
                query = costmap.query(predicted[None, :])
                predicted_distance = float(np.asarray(query.distance_m).ravel()[0])
                map_height = float(np.asarray(query.height_m).ravel()[0])
            rows.append({
                "t": float(plan.time_s), "foot": int(foot),
                "predicted_xy": [float(predicted[0]), float(predicted[1])],
                "executed_xy": [float(executed[0]), float(executed[1])],
                # Distance from the prediction to the nearest ground-truth unsafe point.
                "truth_clearance_m": truth_clearance(terrain, *predicted),
                "command_vx": float(plan.commands[0][0]),
                "command_vy": float(plan.commands[0][1]),
                # The command of the footstep before (in effect during the swing that ended
                # at the plan's start).
                "previous_command_vy": float(before.command_before[1]),
                "com_vx": float(before.v_com_B[0]),
                "com_vy": float(before.v_com_B[1]),
                "com_yaw_rate": float(before.v_com_B[2]),
                "roll_rad": roll,
                "com_error_along": float(c * com_error[0] + s * com_error[1]),
                "com_error_across": float(-s * com_error[0] + c * com_error[1]),
                "yaw_error_rad": float(np.angle(np.exp(1j * (record.yaw - plan.com_poses_W[0][2])))),
                "error_along": float(c * error[0] + s * error[1]),
                "error_across": float(-s * error[0] + c * error[1]),
                "level_change": float(z_pred - lift_z[foot]) if np.isfinite(z_pred * lift_z[foot]) else None,
                "executed_level_change": (float(z_exec - lift_z[foot])
                                          if np.isfinite(z_exec * lift_z[foot]) else None),
                "predicted_distance_m": predicted_distance,
                "predicted_unsafe": bool(terrain.is_unsafe_foothold(*predicted)),
                # The map's height at the prediction minus the terrain's (NaN: unknown there).
                "map_height_error_m": (map_height - z_pred if map_height is not None
                                       and np.isfinite(map_height) and np.isfinite(z_pred)
                                       else None),
                "unsafe": unsafe,
                "kind": edge_kind(terrain, *executed) if unsafe else None,
            })
    return {"name": name, "map": map_source, "reason": outcome.result["reason"],
            "success": outcome.result["success"], "fell": outcome.result["fell"],
            "sim_time_s": outcome.result["sim_time_s"], "rows": rows}


def summarise(runs):
    rows = [dict(r, name=run["name"], map=run["map"]) for run in runs for r in run["rows"]]
    unsafe = [r for r in rows if r["unsafe"]]
    lines = []
    lines.append(f"{len(runs)} runs, {sum(run['success'] for run in runs)} successes; "
                 f"{len(rows)} executed swing feet, {len(unsafe)} unsafe touchdowns in "
                 f"{len({(r['name'], r['map']) for r in unsafe})} runs.")
    lines.append("")
    lines.append("| kind | touchdowns | predicted unsafe | median error along (m) | median |error across| (m) | "
                 "median command vx | median |command - CoM vx| | median predicted clearance (m) |")
    lines.append("| --- | --- | --- | --- | --- | --- | --- | --- |")
    kinds = sorted({r["kind"] for r in unsafe})
    for kind in kinds:
        group = [r for r in unsafe if r["kind"] == kind]
        clear = [r["predicted_distance_m"] for r in group if r["predicted_distance_m"] is not None]
        lines.append(
            f"| {kind} | {len(group)} | {sum(r['predicted_unsafe'] for r in group)} | "
            f"{np.median([r['error_along'] for r in group]):+.3f} | "
            f"{np.median([abs(r['error_across']) for r in group]):.3f} | "
            f"{np.median([r['command_vx'] for r in group]):.2f} | "
            f"{np.median([abs(r['command_vx'] - r['com_vx']) for r in group]):.2f} | "
            f"{np.median(clear) if clear else float('nan'):.3f} |")
    lines.append("")
    lines.append("Error along the heading of every executed swing foot, by the level change "
                 "under its prediction and the first command's forward speed (median / 10 % / 90 %, m):")
    lines.append("")
    lines.append("| level change | vx < 0.4 | 0.4 <= vx < 0.7 | vx >= 0.7 |")
    lines.append("| --- | --- | --- | --- |")
    bands = [("down > 2 cm", lambda d: d < -0.02), ("level", lambda d: abs(d) <= 0.02),
             ("up > 2 cm", lambda d: d > 0.02)]
    speeds = [lambda v: v < 0.4, lambda v: 0.4 <= v < 0.7, lambda v: v >= 0.7]
    for label, band in bands:
        cells = []
        for speed in speeds:
            e = [r["error_along"] for r in rows if r["level_change"] is not None
                 and band(r["level_change"]) and speed(r["command_vx"])]
            cells.append(f"{np.median(e):+.3f} / {np.percentile(e, 10):+.3f} / "
                         f"{np.percentile(e, 90):+.3f} (n {len(e)})" if e else "-")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Error across the heading (|error|, m) of every executed swing foot, by the "
                 "speed change |first command - CoM forward speed|:")
    lines.append("")
    lines.append("| speed change (m/s) | swing feet | median | 90 % | 99 % | unsafe |")
    lines.append("| --- | --- | --- | --- | --- | --- |")
    dv = np.array([abs(r["command_vx"] - r["com_vx"]) for r in rows])
    across = np.array([abs(r["error_across"]) for r in rows])
    for lo, hi in ((0.0, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.7), (0.7, np.inf)):
        m = (dv >= lo) & (dv < hi)
        if m.any():
            q = np.percentile(across[m], [50, 90, 99])
            lines.append(f"| {lo:g}-{hi:g} | {int(m.sum())} | {q[0]:.3f} | {q[1]:.3f} | {q[2]:.3f} | "
                         f"{sum(r['unsafe'] for r, k in zip(rows, m) if k)} |")
    vy = np.array([abs(r["com_vy"]) for r in rows])
    lines.append("")
    lines.append(f"The CoM's sideways speed when each footstep was planned: |vy| median "
                 f"{np.median(vy):.2f} m/s, 90 % {np.percentile(vy, 90):.2f} m/s.")
    pairs = [(a, b) for a, b in zip(rows, rows[1:])
             if (a["name"], a["map"], a["t"]) == (b["name"], b["map"], b["t"])]
    if len(pairs) > 2:
        pa = np.array([[a["error_across"], b["error_across"]] for a, b in pairs])
        lines.append("")
        lines.append(f"The two feet of a swing pair err together: correlation of their errors "
                     f"across the heading {np.corrcoef(pa[:, 0], pa[:, 1])[0, 1]:.2f} over "
                     f"{len(pairs)} pairs (half their difference: median "
                     f"{np.median(np.abs(pa[:, 0] - pa[:, 1])) / 2:.3f} m).")
    lines += ["", "The map's clearance at each prediction (its distance to the nearest unsafe "
              "cell) against the ground truth's (the distance to the nearest point the contract "
              "calls unsafe, on a 1 cm grid), and how often a foot planned that clear landed "
              "unsafe:", "",
              "| map | map clearance (m) | swing feet | unsafe | share | truth clearance median "
              "(m) | truth clearance <= 0.02 m |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for map_source in sorted({r["map"] for r in rows}):
        mine = [r for r in rows if r["map"] == map_source and r["predicted_distance_m"] is not None]
        d = np.array([r["predicted_distance_m"] for r in mine])
        truth = np.array([r["truth_clearance_m"] for r in mine])
        unsafe_ = np.array([r["unsafe"] for r in mine])
        for lo, hi in ((0.055, 0.065), (0.065, 0.085), (0.085, 0.105), (0.105, 0.13), (0.13, np.inf)):
            m = (d >= lo) & (d < hi)
            if m.any():
                lines.append(f"| {map_source} | {lo:g}-{hi:g} | {int(m.sum())} | "
                             f"{int(unsafe_[m].sum())} | {100 * unsafe_[m].mean():.2f} % | "
                             f"{np.median(truth[m]):.3f} | {int(np.sum(truth[m] <= 0.0201))} |")
        near = truth < 0.10
        if near.any():
            q = np.percentile(d[near] - truth[near], [50, 90])
            lines.append(f"| {map_source} | within 0.10 m of a hazard: map minus truth clearance "
                         f"median {q[0]:+.3f}, 90 % {q[1]:+.3f} m | {int(near.sum())} | | | | |")
    for map_source in sorted({r["map"] for r in rows}):
        e = np.array([r["map_height_error_m"] for r in rows if r["map"] == map_source
                      and r.get("map_height_error_m") is not None])
        if len(e):
            q = np.percentile(np.abs(e), [50, 90, 99])
            lines.append("")
            lines.append(f"The {map_source} map's height at the predicted footholds against the "
                         f"terrain's: |error| median {q[0]:.3f} m, 90 % {q[1]:.3f} m, 99 % "
                         f"{q[2]:.3f} m; more than 2 cm off at {int(np.sum(np.abs(e) > 0.02))} "
                         f"of {len(e)} footholds.")
    falls = [run for run in runs if run.get("fell")]
    if falls:
        lines.append("")
        lines.append(f"Falls: {len(falls)}. The touchdowns in the last second before each:")
        lines.append("")
        for run in falls:
            last = [r for r in run["rows"] if r["t"] >= run["sim_time_s"] - 1.0]
            text = "; ".join(
                f"t {r['t']:.2f} foot {r['foot']} "
                + (f"UNSAFE ({r['kind']}), " if r["unsafe"] else "")
                + f"error ({r['error_along']:+.3f}, {r['error_across']:+.3f}), level change "
                f"{r['executed_level_change'] if r['executed_level_change'] is None else round(r['executed_level_change'], 3)}"
                for r in last)
            lines.append(f"- {run['name']} {run['map']} at {run['sim_time_s']:.2f} s ({run['reason']}): "
                         + (text or "no executed footstep"))
    lines.append("")
    lines.append("Unsafe touchdowns, one by one:")
    lines.append("")
    for r in unsafe:
        lines.append(
            f"- {r['name']} {r['map']} t {r['t']:.2f} foot {r['foot']}: {r['kind']}; error "
            f"({r['error_along']:+.3f}, {r['error_across']:+.3f}) m; command vx "
            f"{r['command_vx']:.2f} (CoM {r['com_vx']:.2f}); level change "
            f"{r['level_change'] if r['level_change'] is None else round(r['level_change'], 3)}; "
            f"predicted clearance {r['predicted_distance_m']}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_suite_arguments(parser, terrains=30, maps=["truth"])
    parser.add_argument("--models", default=None, metavar="DIR")
    parser.add_argument("--name", default="unsafe_footholds")
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("--rows", default=None, metavar="OUT.json",
                        help="also write every executed swing foot's row here (with its run's "
                             "name and map)")
    args = parser.parse_args(argv)

    from quadstep.files import check_output_file, write_json_atomic, write_text_atomic
    from quadstep.scenario import DumpScenario
    out_md = os.path.join(ROOT, "analysis", "results", f"{args.name}.md")
    out_json = os.path.join(ROOT, "analysis", "results", f"{args.name}.json")
    if not args.no_write:
        for path in (out_md, out_json):
            check_output_file(path)
    if args.rows:
        check_output_file(args.rows, "--rows")
    from quadstep.errors import UsageError
    try:
        terrains = tuning_terrains(args)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    tasks = [(i, (DumpScenario(t.scenario, t.name, ""), t.name, m, args.planner_set, args.models))
             for i, (t, m) in enumerate((t, m) for t in terrains for m in args.maps)]
    runs = FinishedResults(one_run, tasks, args.workers, each=lambda result: print(
        f"{result['name']} {result['map']}: {result['reason']}", flush=True))
    runs.sort(key=lambda r: (r["map"], int(r["name"].rsplit("_", 1)[1])))
    command = ("`.venv/bin/python analysis/unsafe_footholds.py "
               + (f"--distribution {args.distribution} " if args.distribution else "")
               + "--terrains "
               f"{args.terrains} --first-seed {args.first_seed} --maps {' '.join(args.maps)}"
               + (f" --planner-set \"{args.planner_set}\"" if args.planner_set else "")
               + (f" --models {args.models}" if args.models else "")
               + (f" --name {args.name}" if args.name != "unsafe_footholds" else "") + "`")
    text = (f"# Unsafe footholds traced, tuning seeds {args.first_seed}-"
            f"{args.first_seed + args.terrains - 1}\n\nProduced by {command}.\n\n"
            + summarise(runs))
    print(text)
    if not args.no_write:
        write_text_atomic(out_md, text)
        # The runs and their unsafe touchdowns (every swing foot's row is in the markdown's
        # tables only: thousands of them).
        write_json_atomic(out_json, {
            "command": command, "swing_feet": sum(len(run["rows"]) for run in runs),
            "runs": [dict({k: v for k, v in run.items() if k != "rows"},
                          unsafe=[r for r in run["rows"] if r["unsafe"]]) for run in runs]})
    if args.rows:
        write_json_atomic(args.rows, [dict(r, name=run["name"], map=run["map"])
                                      for run in runs for r in run["rows"]])
    return 0


if __name__ == "__main__":
    sys.exit(main())
