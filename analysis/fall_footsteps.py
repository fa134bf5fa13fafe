"""What the black box cannot do: after which footsteps the controller surrogate falls, by the
swing feet's step down and the speed, in closed-loop walks.

    .venv/bin/python analysis/fall_footsteps.py --walks 300 --workers 2

Walks: A* at N = 5 with PlannerConfig's defaults on the ground-truth map over the
random-terrain benchmark's distribution at training seeds 7000 on (none of the tuning seeds
0-59, the test seeds 1000-1099, the terrain correction's 5000-5199, the foothold error's
6000 on). Every replan with a footstep is a row: what the planner knew when it chose it (each
swing foot's level change at its predicted foothold, from the ground truth, against the
ground it lifted off; the CoM's forward speed). A run's last LAST_STEPS
replans before a fall are the footsteps it fell after (after the last replan the robot
often staggers for a second without a full stance, so no time window serves). Writes
analysis/results/fall_footsteps.md and .json: the fall rate per footstep by the deeper swing
foot's step down and the CoM's speed.
"""

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "src"))

from quadstep.evaluation.cluster import FinishedResults  # noqa: E402

FIRST_SEED = 7000
LAST_STEPS = 2
DOWN_BINS_M = ((-0.001, 0.02), (0.02, 0.06), (0.06, 0.2))
SPEED_BINS_MPS = ((-1.0, 0.5), (0.5, 0.8), (0.8, 2.0))


def walk(seed):
    """One walk's rows [deeper step down, other step down, CoM vx] (m, m, m/s) per replan,
    and its outcome."""
    from quadstep.evaluation.runs import RunTraversal
    from quadstep.motion_models.dataset import DIAGONAL_FEET
    from quadstep.motion_models.terrain import MAX_LEVEL_CHANGE_M
    from terrain_correction import benchmark_training_scenario
    outcome = RunTraversal(benchmark_training_scenario(seed), f"train{seed}", map_source="truth",
                           seed=0, keep_plans=True)
    terrain = outcome.traversal.world.terrain
    records = outcome.records
    times = np.array([r.time_s for r in records])
    rows = []
    for plan in outcome.plans:
        if plan.depth == 0 or len(records) == 0:
            continue
        k = int(np.searchsorted(times, plan.time_s - 1e-6))    # the touchdown it plans from
        state = records[min(k, len(records) - 1)]
        pair = list(DIAGONAL_FEET[int(plan.swing_diagonals[0])])
        lift = state.p_com_W + (state.R_WB @ state.feet_rel_B.T).T
        lift_z = terrain.height_at(lift[pair, 0], lift[pair, 1])
        to = np.asarray(plan.footholds_W[0], float)
        to_z = terrain.height_at(to[:, 0], to[:, 1])
        # A level change beyond the planner's MAX_LEVEL_CHANGE_M (into a gap) counts as none,
        # as the planner's own terrain features count it.
        dh = np.where(np.isfinite(to_z * lift_z) & (np.abs(to_z - lift_z) <= MAX_LEVEL_CHANGE_M),
                      to_z - lift_z, 0.0)
        down = np.sort(np.maximum(-dh, 0.0))[::-1]
        rows.append([float(down[0]), float(down[1]), float(state.v_com_B[0])])
    return {"seed": seed, "rows": rows, "fell": bool(outcome.result["fell"]),
            "reason": outcome.result["reason"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walks", type=int, default=300)
    parser.add_argument("--first-seed", type=int, default=FIRST_SEED)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--name", default="fall_footsteps")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="the model set the table is written to (default: the surrogate's)")
    parser.add_argument("--no-write", action="store_true", help="do not write fall_risk.json")
    parser.add_argument("--from-results", action="store_true",
                        help="write fall_risk.json from the committed results JSON, no walks")
    args = parser.parse_args(argv)
    from quadstep.motion_models import default_model_set_dir
    models_dir = args.models or default_model_set_dir()
    if args.from_results:
        import json
        with open(os.path.join(HERE, "results", f"{args.name}.json")) as f:
            print("wrote", table_model(json.load(f)).save(models_dir))
        return 0
    from quadstep.files import check_output_file, write_json_atomic, write_text_atomic
    out_md = os.path.join(HERE, "results", f"{args.name}.md")
    out_json = os.path.join(HERE, "results", f"{args.name}.json")
    for path in (out_md, out_json):
        check_output_file(path)
    seeds = list(range(args.first_seed, args.first_seed + args.walks))
    walks = FinishedResults(walk, [(i, (s,)) for i, s in enumerate(seeds)], args.workers)
    walks.sort(key=lambda w: w["seed"])
    X = np.array([r for w in walks for r in w["rows"]], float).reshape(-1, 3)
    y = np.concatenate([np.arange(len(w["rows"])) >= len(w["rows"]) - LAST_STEPS if w["fell"]
                        else np.zeros(len(w["rows"]), bool) for w in walks])
    falls = sum(w["fell"] for w in walks)
    lines = [f"# After which footsteps the surrogate falls ({args.name})", "",
             f"Produced by `.venv/bin/python analysis/fall_footsteps.py --walks {args.walks}"
             + (f" --first-seed {args.first_seed}" if args.first_seed != FIRST_SEED else "")
             + "`: " + f"{len(walks)} walks (benchmark distribution, training seeds {seeds[0]}-"
             f"{seeds[-1]}, A* N = 5, defaults, truth map), {falls} falls; {len(y)} planned "
             f"footsteps, {int(y.sum())} of them among a fallen run's last {LAST_STEPS}.", "",
             "Falls per 100 footsteps (footsteps in brackets), by the deeper swing foot's step "
             "down at its predicted foothold and the CoM's forward speed when planned:", "",
             "| step down | " + " | ".join(f"CoM vx {lo:g}-{hi:g} m/s" if lo > -1 else f"CoM vx < {hi:g} m/s"
                                          for lo, hi in SPEED_BINS_MPS) + " |",
             "| --- | " + " | ".join("---" for _ in SPEED_BINS_MPS) + " |"]
    table = []
    for lo, hi in DOWN_BINS_M:
        cells = []
        for vlo, vhi in SPEED_BINS_MPS:
            m = (X[:, 0] > lo) & (X[:, 0] <= hi) & (X[:, 2] > vlo) & (X[:, 2] <= vhi)
            rate = 100.0 * y[m].mean() if m.any() else float("nan")
            table.append({"down_m": [lo, hi], "com_vx_mps": [vlo, vhi], "footsteps": int(m.sum()),
                          "falls_per_100": rate})
            cells.append(f"{rate:.1f} ({int(m.sum())})")
        label = "none (< 2 cm)" if lo < 0 else f"{100 * lo:g}-{100 * hi:g} cm"
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    both = (X[:, 0] > 0.02) & (X[:, 1] > 0.02)
    lines += ["", f"Both swing feet stepping down > 2 cm: {100.0 * y[both].mean():.1f} falls per 100 "
              f"({int(both.sum())} footsteps); otherwise {100.0 * y[~both].mean():.1f} "
              f"({int((~both).sum())}).", "",
              "Walk outcomes: " + "; ".join(
                  f"{r}: {n}" for r, n in sorted({w['reason']: sum(v['reason'] == w['reason'] for v in walks)
                                                  for w in walks}.items())) + "."]
    text = "\n".join(lines) + "\n"
    print(text)
    document = {"walks": len(walks), "falls": falls, "last_steps": LAST_STEPS,
                "table": table, "seeds": [seeds[0], seeds[-1]]}
    write_text_atomic(out_md, text)
    write_json_atomic(out_json, document)
    if not args.no_write:
        print("wrote", table_model(document).save(models_dir))
    return 0


def table_model(document):
    """The motion_models.fall_risk.FallRiskTable of a results document: its falls per
    footstep per (step down, speed) bin (a bin without footsteps: 0)."""
    from quadstep.motion_models.fall_risk import FallRiskTable
    rates = np.zeros((len(DOWN_BINS_M), len(SPEED_BINS_MPS)))
    for cell in document["table"]:
        i = [list(b) for b in DOWN_BINS_M].index(list(cell["down_m"]))
        j = [list(b) for b in SPEED_BINS_MPS].index(list(cell["com_vx_mps"]))
        rate = cell["falls_per_100"]
        rates[i, j] = 0.0 if rate is None or not np.isfinite(rate) else rate / 100.0
    edges = lambda bins: [bins[0][0]] + [hi for _, hi in bins]  # noqa: E731
    return FallRiskTable(edges(DOWN_BINS_M), edges(SPEED_BINS_MPS), rates, {
        "source": "analysis/fall_footsteps.py", "walks": document["walks"],
        "falls": document["falls"], "seeds": document["seeds"],
        "label": f"a fallen run's last {document['last_steps']} planned footsteps"})


if __name__ == "__main__":
    sys.exit(main())
