"""Fits the start correction (motion_models/start.py) from closed-loop starts, and reports it.

    .venv/bin/python analysis/closed_loop_data.py --walks 200 --out DATA
    .venv/bin/python analysis/start_correction.py --data DATA --models DIR   # writes DIR/start.json

The footsteps from each walk's first touchdown (the samples of DATA's closed-loop walks whose
previous CoM velocity is exactly zero after a first command: `is_first_touchdown`) are the
data. Each one's
residual of the model set's variant (measured - predicted, the 8 outputs of
motion_models/attitude.py, base frame) is fitted against the footstep's forward speed change
(fit_start_correction). The walks are split by seed parity into a fitting and a held-out
half to report the error with and without the correction, per command; the correction
written into the model set is then fitted on every walk. Writes
analysis/results/NAME.md and .json.
"""

import argparse
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "analysis", "results")


def start_samples(data, models):
    """(speed change (n,), swing diagonal (n,), residuals (n, 8), commands (n,), walk seeds
    (n,), CoM forward speeds (n,)) of the dataset's closed-loop first-touchdown footsteps
    under `models`."""
    from quadstep.motion_models.features import V_COM_VX, V_REF_VX
    from quadstep.motion_models.start import is_first_touchdown
    run = np.asarray(data.run_id).astype(str)
    # A sample's v_ref_prev is the command of the swing that ended at its touchdown: the
    # planner state's v_ref there.
    first = np.array([r.startswith("closed_loop_") and is_first_touchdown(v, c)
                      for r, v, c in zip(run, data.v_com_prev_B, data.v_ref_prev)], bool)
    residuals = data.outputs_B - models.predict_inputs(data.inputs,
                                                       swing_diagonal=data.swing_diagonal)
    X = data.inputs
    seeds = np.array([int(r.rsplit("_", 1)[1]) if f else -1 for r, f in zip(run, first)])
    return (X[first, V_REF_VX] - X[first, V_COM_VX], data.swing_diagonal[first],
            residuals[first], X[first, V_REF_VX], seeds[first], X[first, V_COM_VX])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", required=True, metavar="DIR",
                        help="a dataset of analysis/closed_loop_data.py")
    parser.add_argument("--models", default=None, metavar="DIR",
                        help="the model set whose residuals are fitted and that start.json is "
                        "written into (default: the surrogate's, models/motion/surrogate)")
    parser.add_argument("--name", default="start_correction",
                        help="results file name under analysis/results")
    parser.add_argument("--no-write", action="store_true",
                        help="report only; do not write the model set's start.json")
    args = parser.parse_args(argv)

    from quadstep.errors import UsageError
    from quadstep.motion_models import default_model_set_dir
    from quadstep.motion_models.dataset import read_dataset
    from quadstep.motion_models.model_set import MotionModelSet
    from quadstep.motion_models.start import fit_start_correction
    from quadstep.scenario import PlannerConfig
    folder = args.models or default_model_set_dir()
    variant = PlannerConfig().model_variant
    try:
        data = read_dataset(args.data)
        models = MotionModelSet.load(folder, variant=variant)
        dv, diagonal, residuals, command, seeds, vx = start_samples(data, models)
        if len(dv) < 2:
            raise UsageError(f"{args.data}: {len(dv)} closed-loop first-touchdown footsteps; "
                             f"at least 2 are needed (write it with analysis/closed_loop_data.py)")
    except UsageError as e:
        print(f"start_correction.py: error: {e}", file=sys.stderr)
        return 2
    fitting, held_out = seeds % 2 == 0, seeds % 2 == 1
    half = fit_start_correction(dv[fitting], diagonal[fitting], residuals[fitting])
    after = residuals[held_out] - half.correction(dv[held_out], diagonal[held_out])
    rows = []
    for c in np.unique(command[held_out]):
        m = command[held_out] == c
        rows.append({"command_vx": float(c), "footsteps": int(m.sum()),
                     "feet_dx_before": float(residuals[held_out][m, 3].mean()),
                     "feet_dx_after": float(after[m, 3].mean()),
                     "feet_dy_before": float(residuals[held_out][m, 4].mean()),
                     "feet_dy_after": float(after[m, 4].mean()),
                     "com_dx_before": float(residuals[held_out][m, 0].mean()),
                     "com_dx_after": float(after[m, 0].mean())})
    rmse = {"before": np.sqrt(np.mean(residuals[held_out][:, 3:5] ** 2)).round(4).tolist(),
            "after": np.sqrt(np.mean(after[:, 3:5] ** 2)).round(4).tolist()}
    final = fit_start_correction(dv, diagonal, residuals)
    data_arg = os.path.relpath(os.path.abspath(args.data), ROOT)
    final.meta.update({"source": "analysis/start_correction.py",
                       "data": data_arg,
                       "model_variant": variant, "footsteps": int(len(dv)),
                       "walk_seeds": [int(seeds.min()), int(seeds.max())]})
    written = None if args.no_write else final.save(folder)
    command_line = (f"`.venv/bin/python analysis/start_correction.py --data {data_arg}"
                    + (f" --models {args.models}" if args.models else "")
                    + (f" --name {args.name}" if args.name != "start_correction" else "")
                    + (" --no-write" if args.no_write else "") + "`")
    lines = [f"# The start correction: the footstep from a run's first touchdown",
             "",
             f"Produced by {command_line}, the data from `.venv/bin/python "
             f"analysis/closed_loop_data.py --closed-loop-only` "
             f"({data.meta.get('closed_loop', {}).get('walks')} walks of the defaults, terrain "
             f"seeds {data.meta.get('closed_loop', {}).get('seeds')} of the random-terrain "
             f"benchmark's distribution): "
             f"{len(dv)} first-touchdown footsteps of the {variant} models; fitted on the "
             f"even walks, held out on the odd ones ({int(held_out.sum())} footsteps).",
             "",
             "| command vx (m/s) | footsteps | swing feet dx: before / after (cm) | "
             "swing feet dy: before / after (cm) | CoM dx: before / after (cm) |",
             "| --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append(f"| {r['command_vx']:.1f} | {r['footsteps']} | "
                     f"{100 * r['feet_dx_before']:+.2f} / {100 * r['feet_dx_after']:+.2f} | "
                     f"{100 * r['feet_dy_before']:+.2f} / {100 * r['feet_dy_after']:+.2f} | "
                     f"{100 * r['com_dx_before']:+.2f} / {100 * r['com_dx_after']:+.2f} |")
    lines += ["", f"Held-out swing feet (dx, dy) RMSE: {rmse['before']} m before, "
              f"{rmse['after']} m after (measured - predicted; before: the models alone). "
              f"The starts' CoM forward speed at the first touchdown: {vx.min():.3f}-"
              f"{vx.max():.3f} m/s; commands {command.min():.1f}-{command.max():.1f} m/s.", "",
              f"Written (fitted on every walk, footsteps per diagonal "
              f"{final.meta['samples']}): swing feet dx {100 * final.weights[1, 0, 3]:+.2f} cm "
              f"{100 * final.weights[1, 1, 3]:+.2f} cm per 0.1 m/s of speeding up (diagonal 1)"
              + (f"; {os.path.relpath(written, ROOT)}" if written else "; not written") + "."]
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, f"{args.name}.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(RESULTS, f"{args.name}.json"), "w") as f:
        json.dump({"command": command_line, "rows": rows, "rmse": rmse,
                   "weights": final.weights.tolist(), "meta": final.meta}, f, indent=1)
        f.write("\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
