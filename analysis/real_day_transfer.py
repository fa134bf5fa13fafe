"""Motion models of the real Aliengo on days they never saw: fits, inputs and velocity labels, leave one day out.

Usage (from the repository root; LOGS is your copy of the three logs, data/README.md):
  python analysis/real_day_transfer.py --logs LOGS   # writes analysis/results/real_day_transfer.{md,json}

Issue 17, part 1. For each day of the logs, every candidate is fitted on the other day(s) and
scored on the day left out. A candidate's settings (ridge penalty, filter weight, inputs) are
chosen by 5-fold cross-validation over contiguous blocks of the days it is fitted on (the held-out
day never chooses anything); every grid point's cross-validated figures are reported.

Candidates:
  - sample: the importer's default (the logged velocity estimate at the touchdown), least squares;
  - ridge: the linear models by ridge regression on standardised inputs (`quadstep fit
    --ridge-alpha`), the penalty chosen per model on the training days;
  - inputs: the paper's input without the inputs that may not transfer across days (the feet,
    their y, the previous command, the whole t-1 history; `quadstep fit --drop-inputs`), each
    alone, and the set chosen on the training days;
  - mirror: trained on the left-right mirror image too (`quadstep fit --mirror`);
  - filtered w: the velocity f(t) = w s(t) + (1 - w) f(t-1) over the session's touchdowns
    (`import-log --velocity filtered --filter-weight w`), as input at t and t-1 and as the CVM's
    label at t+1 (the planner chains the CVM's output into the next input: one definition);
    every w of the grid, and w chosen on the training days;
  - turn rule step (`import-log --turn-rule step`);
  - one-step-only features the model format has no column for (plain least squares, on the rows
    whose previous touchdown is a kept sample too, beside the default on the same rows): hinge
    terms of the command and velocity at 0.3, 0.6, 0.9 m/s (per-speed regime), and the previous
    step's CoM and swing-feet x displacement and duration.

Errors are RMSE: "x" is the paper's metric (x component), "x+y" ours (pooled). A `filtered`
CVM error is on its own label, which is smoother by construction: f(t+1) - f^(t+1) =
w (s(t+1) - s^(t+1)), so its error is w times the error of the same model predicting the next raw
estimate s(t+1); that figure ("CVM x on s") is reported beside it and is what compares with
the sample label. The chained figures (CoM x after 5 steps, and that step's swing-feet x, each
velocity input the previous CVM prediction, as the planner predicts) do not depend on the
definition.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import real_velocity_labels as labels  # noqa: E402

from quadstep.files import write_json_atomic, write_text_atomic  # noqa: E402
from quadstep.motion_models.dataset import FEET_REL, V_COM_PREV, V_REF_PREV  # noqa: E402
from quadstep.motion_models.importers import aliengo_footsteps as importer  # noqa: E402

OUT = "analysis/results/real_day_transfer"
DAYS = labels.DAYS
MODELS = labels.MODELS
GOAL = labels.PAPER                                   # the paper's Table I (x): the goals
ALPHAS = (0.0, 0.01, 0.1, 1.0, 10.0, 100.0)
WEIGHTS = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3)
INPUT_SETS = {
    "paper's input": (),
    "w/o feet": tuple(FEET_REL),
    "w/o feet y": tuple(n for n in FEET_REL if n.endswith("_y_m")),
    "w/o v_ref(t-1)": tuple(V_REF_PREV),
    "w/o t-1 history": tuple(V_COM_PREV + V_REF_PREV),
    "w/o feet, w/o v_ref(t-1)": tuple(FEET_REL + V_REF_PREV),
}
HINGE_KNOTS_MPS = (0.3, 0.6, 0.9)


def one_step_criterion(e):
    """Definition-independent: the worst of CDM x and FDM x over their goals."""
    return max(e["x"]["cdm"] / GOAL["cdm"], e["x"]["fdm"] / GOAL["fdm"])


def all_models_criterion(e):
    """Within one velocity definition: the worst of the three x errors over their goals."""
    return max(e["x"][m] / GOAL[m] for m in MODELS)


def with_sample_label(e, weight):
    """Adds the CVM's x error on the raw next estimate s(t+1) (= the filtered label's error / w)."""
    e = dict(e)
    e["cvm_x_on_sample_label"] = e["x"]["cvm"] / weight
    return e


def evaluate(train, test, **fit_options):
    """labels.evaluate, plus the x figures on the test rows inside the training command range."""
    e = labels.evaluate(train, test, **fit_options)
    inside = test.v_ref[:, 0] <= train.v_ref[:, 0].max() + 1e-9
    e["in_range"] = ({"n_test": int(inside.sum()), "x": labels.evaluate(train, test.subset(inside), **fit_options)["x"]}
                     if not inside.all() else {"n_test": int(inside.sum()), "x": e["x"]})
    return e


def per_command(train, test):
    """The default's held-out x errors per commanded speed: n, bias (mean error) and RMSE."""
    from quadstep.motion_models.fitting import fit_model_set
    from quadstep.motion_models.model_set import MotionModelSet
    from quadstep.motion_models.score import prediction_errors
    documents, _ = fit_model_set(train, test, variants=("full",), per_diagonal=False)
    models = MotionModelSet({m: documents[m]["variants"]["full"] for m in MODELS}, "full")
    e = prediction_errors(models, test)
    x = {"cdm": e["cdm"][:, 0], "fdm": e["fdm"][..., 0], "cvm": e["cvm"][:, 0]}
    command = np.round(test.v_ref[:, 0], 1)
    return {f"{c:.1f}": {"n": int(np.sum(command == c)),
                         **{m: {"bias": float(np.mean(x[m][command == c])), "rmse": labels.rmse(x[m][command == c])}
                            for m in MODELS}} for c in np.unique(command)}


def choose_alphas(train):
    """Per model, the ridge penalty of ALPHAS with the least cross-validated x error on `train`."""
    grid = {a: labels.blocked_cv(train, ridge_alpha=a) for a in ALPHAS}
    chosen = {m: min(ALPHAS, key=lambda a: (grid[a]["x"][m], a)) for m in MODELS}
    return chosen, {f"{a:g}": {"x": grid[a]["x"], "chained": grid[a]["chained"]} for a in ALPHAS}


def previous_index(data):
    """prev[j]: the sample whose t+1 is sample j's touchdown (same run), or -1."""
    nxt = labels.successor(data)
    prev = np.full(len(data), -1)
    prev[nxt[nxt >= 0]] = np.flatnonzero(nxt >= 0)
    return prev


def extra_features(data, kind):
    """(rows with a kept previous sample, inputs) for the one-step-only candidates."""
    prev = previous_index(data)
    rows = np.flatnonzero(prev >= 0)
    X = data.inputs[rows]
    if kind == "paper's input (same rows)":
        return rows, X
    if kind == "+ hinge terms (speed regimes)":
        v_ref, v_com = X[:, 6], X[:, 0]
        return rows, np.column_stack([X] + [np.maximum(v - k, 0.0) for v in (v_ref, v_com) for k in HINGE_KNOTS_MPS])
    if kind == "+ previous step (CoM dx, feet dx, dt)":
        p = prev[rows]
        return rows, np.column_stack([X, data.com_displacement_B[p, 0], data.swing_foot_displacement_B[p, 0],
                                      data.dt_s[p]])
    raise ValueError(kind)


EXTRA_KINDS = ("paper's input (same rows)", "+ hinge terms (speed regimes)", "+ previous step (CoM dx, feet dx, dt)")


def least_squares_x(train, test, kind):
    """One-step x RMSE of plain least squares on `kind`'s inputs (no model-set format)."""
    out = {}
    rows_a, Xa = extra_features(train, kind)
    rows_b, Xb = extra_features(test, kind)
    targets = {"cdm": lambda d: d.com_displacement_B[:, 0], "fdm": lambda d: d.swing_foot_displacement_B[:, 0],
               "cvm": lambda d: d.v_com_next_B[:, 0]}
    keep = np.ptp(Xa, axis=0) > 1e-9
    A = np.column_stack([Xa[:, keep], np.ones(len(Xa))])
    B = np.column_stack([Xb[:, keep], np.ones(len(Xb))])
    for m, target in targets.items():
        coef, *_ = np.linalg.lstsq(A, target(train)[rows_a], rcond=None)
        out[m] = labels.rmse(B @ coef - target(test)[rows_b])
    return {"n_train": int(len(rows_a)), "n_test": int(len(rows_b)), "x": out}


def extra_cv(train, kind):
    block = labels.cv_blocks(train)
    folds = [least_squares_x(train.subset(block != k), train.subset(block == k), kind) for k in range(labels.FOLDS)]
    n = sum(f["n_test"] for f in folds)
    return {"n_test": n, "x": {m: float(np.sqrt(sum(f["n_test"] * f["x"][m] ** 2 for f in folds) / n)) for m in MODELS}}


def turn_drop_breakdown(logs, files):
    """What the turn-on-the-spot rule (turn rule span, velocity sample) drops on one day: the
    command at t, whether the sample's own step t -> t+1 turns or only a step of its history
    does (the rows turn rule `step` keeps), and the labels of the dropped rows beside those of
    the kept rows commanded 0.0 m/s (RMS per step)."""
    out = {"dropped": 0, "command_zero_at_t": 0, "own_step_turns": 0, "only_history_turns": 0}
    labels_of = {"dropped": [], "kept_command_zero": []}
    for name in files:
        with open(os.path.join(logs, name), errors="replace") as f:
            lines = [line for line in f if line.strip()]
        kept = {}
        for label, options in (("span", {}), ("step", {"turn_rule": "step"}), ("never", {"turn_threshold_rad": 1e9})):
            kept[label] = importer.import_lines(lines, name, **options)[0]
        times = {k: np.round(v["time_s"], 6) for k, v in kept.items()}
        # with the threshold out of reach no row turns: the rows it adds are the turn drops
        turned = ~np.isin(times["never"], times["span"])
        history_only = turned & np.isin(times["never"], times["step"])
        never = kept["never"]
        zero = np.abs(never["v_ref_vx_mps"]) < 1e-9
        out["dropped"] += int(turned.sum())
        out["command_zero_at_t"] += int((turned & zero).sum())
        out["only_history_turns"] += int(history_only.sum())
        out["own_step_turns"] += int((turned & ~history_only).sum())
        for key, rows in (("dropped", turned), ("kept_command_zero", ~turned & zero)):
            labels_of[key].append(np.column_stack([never[c][rows] for c in ("com_dx_m", "com_dyaw_rad", "swing_foot_dx_m")]))
    out["command_nonzero_at_t"] = out["dropped"] - out["command_zero_at_t"]
    for key, parts in labels_of.items():
        L = np.concatenate(parts)
        out[f"rms_{key}"] = {"n": int(len(L)), **{c: labels.rmse(L[:, k]) for k, c in
                                                    enumerate(("com_dx_m", "com_dyaw_rad", "swing_foot_dx_m"))}}
    return out


def run(logs):
    days, counts = {}, {}
    for w in WEIGHTS:
        for day, files in DAYS.items():
            days[("filtered", w, day)], counts[("filtered", w, day)] = labels.import_day(logs, files, "filtered", "span", w)
    for day, files in DAYS.items():
        days[("sample", day)], counts[("sample", day)] = labels.import_day(logs, files, "sample", "span")
        days[("step", day)], counts[("step", day)] = labels.import_day(logs, files, "sample", "step")

    def train_of(key, held):
        parts = [days[key + (d,)] for d in DAYS if d != held]
        return labels.merge(parts, parts[0].meta["velocity_definition"])

    result = {}
    for held in DAYS:
        rows, selection = [], {}
        train, test = train_of(("sample",), held), days[("sample", held)]

        def add(name, e, settings=None, definition="sample"):
            rows.append({"candidate": name, "settings": settings or {}, "definition": definition, **e})

        add("sample (default: least squares, paper's input)", evaluate(train, test))
        alphas, grid = choose_alphas(train)
        selection["ridge"] = {"grid": grid, "chosen": alphas, "criterion": "each model's cross-validated x RMSE"}
        add("sample, ridge (alpha per model chosen on the training days)",
            evaluate(train, test, ridge_alpha=alphas), {"ridge_alpha": alphas})
        for a in ALPHAS[1:]:
            add(f"sample, ridge alpha {a:g} (every model)", evaluate(train, test, ridge_alpha=a), {"ridge_alpha": a})
        input_cv = {}
        for label, drop in INPUT_SETS.items():
            input_cv[label] = labels.blocked_cv(train, drop_inputs=drop)
            if drop:
                add(f"sample, {label}", evaluate(train, test, drop_inputs=drop), {"drop_inputs": list(drop)})
        chosen_inputs = min(INPUT_SETS, key=lambda k: all_models_criterion(input_cv[k]))
        selection["inputs"] = {"grid": {k: {"x": v["x"], "chained": v["chained"]} for k, v in input_cv.items()},
                               "chosen": chosen_inputs,
                               "criterion": "worst of CDM x / 0.011, FDM x / 0.020, CVM x / 0.049 (cross-validated)"}
        add(f"sample, inputs chosen on the training days ({chosen_inputs})",
            evaluate(train, test, drop_inputs=INPUT_SETS[chosen_inputs]),
            {"drop_inputs": list(INPUT_SETS[chosen_inputs])})
        add("sample, mirror augmentation", evaluate(train, test, mirror=True), {"mirror": True})
        add("sample, turn rule step", evaluate(train_of(("step",), held), days[("step", held)]),
            {"turn_rule": "step"})
        weight_cv = {}
        for w in WEIGHTS:
            tr, te = train_of(("filtered", w), held), days[("filtered", w, held)]
            weight_cv[w] = with_sample_label(labels.blocked_cv(tr), w)
            add(f"filtered, w = {w:g}", with_sample_label(evaluate(tr, te), w), {"filter_weight": w},
                f"filtered:{w:g}")
        chosen_w = min(WEIGHTS, key=lambda w: (one_step_criterion(weight_cv[w]), weight_cv[w]["chained"]["com_x_m"]))
        selection["filter_weight"] = {"grid": {f"{w:g}": {"x": v["x"], "cvm_x_on_sample_label": v["cvm_x_on_sample_label"],
                                                          "chained": v["chained"]} for w, v in weight_cv.items()},
                                      "chosen": chosen_w,
                                      "criterion": "worst of CDM x / 0.011 and FDM x / 0.020 (cross-validated; "
                                                   "the CVM's error shrinks with w by construction), ties: chained"}
        tr, te = train_of(("filtered", chosen_w), held), days[("filtered", chosen_w, held)]
        add(f"filtered, w chosen on the training days ({chosen_w:g})",
            with_sample_label(evaluate(tr, te), chosen_w), {"filter_weight": chosen_w}, f"filtered:{chosen_w:g}")
        alphas_w, grid_w = choose_alphas(tr)
        selection["ridge_on_filtered"] = {"grid": grid_w, "chosen": alphas_w}
        add(f"filtered (w {chosen_w:g}) + ridge chosen on the training days",
            with_sample_label(evaluate(tr, te, ridge_alpha=alphas_w), chosen_w),
            {"filter_weight": chosen_w, "ridge_alpha": alphas_w}, f"filtered:{chosen_w:g}")
        add(f"filtered (w {chosen_w:g}) + mirror augmentation",
            with_sample_label(evaluate(tr, te, mirror=True), chosen_w), {"filter_weight": chosen_w, "mirror": True},
            f"filtered:{chosen_w:g}")
        floor = {"sample": labels.blocked_cv(test),
                 f"filtered:{chosen_w:g}": with_sample_label(labels.blocked_cv(te), chosen_w)}
        extra = {}
        for kind in EXTRA_KINDS:
            extra[kind] = {"held_out": least_squares_x(train, test, kind), "cv": extra_cv(train, kind)}
        result[held] = {"rows": rows, "selection": selection, "one_step_only": extra, "own_day_cv": floor,
                        "default_per_command": per_command(train, test)}
        print(held, "done", flush=True)
    drops = {}
    for day in DAYS:
        drops[day] = {"sample": counts[("sample", day)], "step": counts[("step", day)],
                      **{f"filtered:{w:g}": counts[("filtered", w, day)] for w in WEIGHTS},
                      "turn_on_the_spot_breakdown": turn_drop_breakdown(logs, DAYS[day])}
    return {"held_out": result, "drops": drops, "goal_x": GOAL, "horizon": labels.HORIZON,
            "alphas": list(ALPHAS), "weights": list(WEIGHTS)}


def fmt(v):
    return "" if v is None else f"{v:.4f}"


def summary(doc):
    """The leave-one-day-out table of the default and of the candidate chosen on the training days."""
    out = ["## Summary: leave one day out", "",
           "| held-out day | candidate | n test | CDM x (m) | FDM x (m) | CVM x (m/s) | CVM x on s | CDM x+y | FDM x+y | "
           "CVM x+y | goals met |", "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
           f"| - | paper's Table I (x; random split of one day) | | {GOAL['cdm']:.4f} | {GOAL['fdm']:.4f} | "
           f"{GOAL['cvm']:.4f} | | | | | |"]
    for held, r in doc["held_out"].items():
        picks = [r["rows"][0]] + [e for e in r["rows"] if "+ ridge chosen" in e["candidate"]]
        for e in picks:
            met = [m.upper() for m in MODELS if e["x"][m] <= GOAL[m]]
            out.append(f"| {held} | {e['candidate']} | {e['n_test']} | " + " | ".join(fmt(e["x"][m]) for m in MODELS)
                       + f" | {fmt(e.get('cvm_x_on_sample_label', e['x']['cvm']))} | "
                       + " | ".join(fmt(e["xy"][m]) for m in MODELS) + f" | {', '.join(met) or 'none'} |")
    out += ["", "Best held-out figure of any candidate (for information only: the held-out day chooses nothing):", ""]
    for held, r in doc["held_out"].items():
        best = {m: min(r["rows"], key=lambda e: e["x"][m]) for m in ("cdm", "fdm")}
        best_s = min(r["rows"], key=lambda e: e.get("cvm_x_on_sample_label", e["x"]["cvm"]))
        out.append(f"- {held}: CDM x {best['cdm']['x']['cdm']:.4f} ({best['cdm']['candidate']}), FDM x "
                   f"{best['fdm']['x']['fdm']:.4f} ({best['fdm']['candidate']}), CVM x on s "
                   f"{best_s.get('cvm_x_on_sample_label', best_s['x']['cvm']):.4f} ({best_s['candidate']}).")
    out += [""] + reading(doc)
    return out


def reading(doc):
    """What the figures say, each number read from `doc`."""
    H = doc["held_out"]
    a, b = list(H)

    def row(day, prefix):
        return next(e for e in H[day]["rows"] if e["candidate"].startswith(prefix))

    def x(e, m):
        return e.get("cvm_x_on_sample_label", e["x"]["cvm"]) if m == "cvm_s" else e["x"][m]

    d = {day: row(day, "sample (default") for day in H}
    f = {day: row(day, "filtered, w chosen") for day in H}
    w = {day: H[day]["selection"]["filter_weight"]["chosen"] for day in H}
    mir = {day: row(day, "sample, mirror") for day in H}
    step = {day: row(day, "sample, turn rule step") for day in H}
    alphas = {day: H[day]["selection"]["ridge"]["chosen"] for day in H}
    inputs = {day: H[day]["selection"]["inputs"]["chosen"] for day in H}
    per = H[a]["default_per_command"]
    top = max(float(c) for c in per)
    train_top = max(float(c) for c in H[b]["default_per_command"])
    fast = [c for c in per if float(c) > train_top + 1e-9]
    n_fast = sum(per[c]["n"] for c in fast)
    floor = {day: H[day]["own_day_cv"]["sample"] for day in H}
    drops = doc["drops"]
    ridge = {day: row(day, "sample, ridge (alpha per model") for day in H}
    ridge_moves = max(abs(ridge[day]["x"][m] - d[day]["x"][m]) for day in H for m in MODELS)
    mirror_lower = all(mir[day]["x"][m] < d[day]["x"][m] for day in H for m in MODELS)
    meets = {day: [e["settings"]["filter_weight"] for e in H[day]["rows"] if e["candidate"].startswith("filtered, w = ")
                   and e["x"]["cvm"] <= GOAL["cvm"]] for day in H}
    meets_text = "; ".join(f"w <= {max(v):g} on {day}" for day, v in meets.items() if v) or "no w of the grid"
    lines = ["### Reading", "",
             f"- **Ridge** (penalty per model chosen on the training day): {', '.join(f'{k.upper()} {v:g}' for k, v in alphas[a].items())} "
             f"for held-out {a}, {', '.join(f'{k.upper()} {v:g}' for k, v in alphas[b].items())} for {b}; the held-out x figures move "
             f"by at most {ridge_moves:.4f}. The linear models do not overfit: least squares stays.",
             f"- **Inputs**: cross-validation on the training day keeps the paper's input ({inputs[a]}; {inputs[b]}). Without "
             f"the feet, CDM x on {a} goes {x(d[a], 'cdm'):.4f} -> {x(row(a, 'sample, w/o feet'), 'cdm'):.4f} and CVM x "
             f"{x(d[a], 'cvm'):.4f} -> {x(row(a, 'sample, w/o feet'), 'cvm'):.4f}; without v_ref(t-1) the chained 5-step CoM x "
             f"goes {d[a]['chained']['com_x_m']:.4f} -> {row(a, 'sample, w/o v_ref(t-1)')['chained']['com_x_m']:.4f} m. "
             "The feet and the previous command do carry over to the other day.",
             f"- **Filtered velocity**: the training day picks w = {w[a]:g} (held-out {a}) and {w[b]:g} (held-out {b}). "
             f"On {a} it lowers CDM x {x(d[a], 'cdm'):.4f} -> {x(f[a], 'cdm'):.4f} and FDM x {x(d[a], 'fdm'):.4f} -> "
             f"{x(f[a], 'fdm'):.4f}; on {b} it raises them ({x(d[b], 'cdm'):.4f} -> {x(f[b], 'cdm'):.4f}, {x(d[b], 'fdm'):.4f} "
             f"-> {x(f[b], 'fdm'):.4f}). Its own-label CVM x ({x(f[a], 'cvm'):.4f}, {x(f[b], 'cvm'):.4f}) is w times its error "
             f"on the robot's next estimate, which is no better than the default's anywhere ({x(f[a], 'cvm_s'):.4f} against "
             f"{x(d[a], 'cvm_s'):.4f}; {x(f[b], 'cvm_s'):.4f} against {x(d[b], 'cvm_s'):.4f}): a filtered label meets 0.049 by "
             f"being smoother ({meets_text}), not by predicting the robot better. Chained 5-step CoM x: {f[a]['chained']['com_x_m']:.4f} against "
             f"{d[a]['chained']['com_x_m']:.4f}, {f[b]['chained']['com_x_m']:.4f} against {d[b]['chained']['com_x_m']:.4f} m.",
             f"- **Mirror augmentation** {'lowers every' if mirror_lower else 'changes the'} one-step x figure{'' if mirror_lower else 's'} on both days (CDM x {x(mir[a], 'cdm'):.4f} and "
             f"{x(mir[b], 'cdm'):.4f}) but raises our pooled CDM x+y on {b} ({d[b]['xy']['cdm']:.4f} -> "
             f"{mir[b]['xy']['cdm']:.4f}): its y predictions are worse.",
             f"- **Where the CDM misses on {a}**: {n_fast} of its {d[a]['n_test']} rows are commanded above the training "
             f"day's {train_top:.1f} m/s (up to {top:.1f}); at 1.0-{top:.1f} m/s the default's CDM x error is "
             f"{min(per[c]['cdm']['rmse'] for c in per if float(c) >= 1.0):.4f}-{max(per[c]['cdm']['rmse'] for c in per if float(c) >= 1.0):.4f} m "
             f"with a bias of at most {max(abs(per[c]['cdm']['bias']) for c in per if float(c) >= 1.0):.4f} m: scatter, not a wrong slope. "
             f"On the rows inside the training range the default meets the CDM and FDM goals "
             f"({d[a]['in_range']['x']['cdm']:.4f}, {d[a]['in_range']['x']['fdm']:.4f}; n {d[a]['in_range']['n_test']}).",
             f"- **What a day's own data give** (contiguous-block cross-validation within the held-out day, not "
             f"leave-one-day-out): CDM x {floor[a]['x']['cdm']:.4f} and CVM x {floor[a]['x']['cvm']:.4f} on {a}, "
             f"{floor[b]['x']['cdm']:.4f} and {floor[b]['x']['cvm']:.4f} on {b}: the CDM goal over all rows and the CVM goal on "
             "the robot's estimate are beyond this model class even on the day it is fitted on.",
             f"- **Drops**: of the turn-on-the-spot drops, {drops[a]['turn_on_the_spot_breakdown']['command_zero_at_t']} of "
             f"{drops[a]['turn_on_the_spot_breakdown']['dropped']} ({a}) and "
             f"{drops[b]['turn_on_the_spot_breakdown']['command_zero_at_t']} of {drops[b]['turn_on_the_spot_breakdown']['dropped']} "
             f"({b}) are commanded 0.0 m/s at t and turn {drops[a]['turn_on_the_spot_breakdown']['rms_dropped']['com_dyaw_rad']:.2f} and "
             f"{drops[b]['turn_on_the_spot_breakdown']['rms_dropped']['com_dyaw_rad']:.2f} rad per step (RMS) under a yaw command "
             "the log does not record: kept, they would teach the models that a zero command turns the robot (CDM yaw), and "
             f"their swing feet move {drops[a]['turn_on_the_spot_breakdown']['rms_dropped']['swing_foot_dx_m']:.4f} and "
             f"{drops[b]['turn_on_the_spot_breakdown']['rms_dropped']['swing_foot_dx_m']:.4f} m in x (RMS) with the turn while the "
             f"CoM moves {drops[a]['turn_on_the_spot_breakdown']['rms_dropped']['com_dx_m']:.4f} and "
             f"{drops[b]['turn_on_the_spot_breakdown']['rms_dropped']['com_dx_m']:.4f} m. The rule is right. The rows whose own step does not turn (only "
             f"a history step does: {drops[a]['turn_on_the_spot_breakdown']['only_history_turns']} and "
             f"{drops[b]['turn_on_the_spot_breakdown']['only_history_turns']}) are what `--turn-rule step` keeps; with them "
             f"CDM x is {x(step[a], 'cdm'):.4f} and {x(step[b], 'cdm'):.4f} (default {x(d[a], 'cdm'):.4f}, {x(d[b], 'cdm'):.4f}): "
             "no better, so `span` stays.",
             "- **Defaults**: no candidate chosen on the training days is better on both held-out days, so the importer "
             "(`--velocity sample --turn-rule span`) and `fit` (least squares, the paper's input) keep their defaults and "
             "models/motion/aliengo_real is not refitted.", ""]
    return lines


def markdown(doc, command):
    lines = ["# The real Aliengo's motion models on days they never saw (issue 17, part 1)", "",
             f"Produced by `{command}` (src: analysis/real_day_transfer.py). Leave one day out: every candidate is "
             "fitted on the other day and scored on the held-out day; its settings are chosen by 5-fold "
             "cross-validation over contiguous blocks of the day it is fitted on (tables below). "
             "Goals on each held-out day (the paper's Table I, x only): CDM x <= 0.011 m, FDM x <= 0.020 m, "
             "CVM x <= 0.049 m/s.", "",
             "**x** is the paper's metric (x component), **x+y** ours (pooled). **CVM x on s**: the CVM's x error "
             "against the next raw velocity estimate s(t+1) (for `filtered`, its own-label error / w, exactly); "
             "this, not the own-label figure, compares with the sample label. **chained**: CoM x after "
             f"{doc['horizon']} steps and that step's swing-feet x, each velocity input the previous CVM "
             "prediction (the planner's use; independent of the definition). **goals**: which of the three x "
             "goals the held-out figures meet (the CVM on its own label).", ""]
    lines += summary(doc)
    for held, r in doc["held_out"].items():
        lines += [f"## Held-out day {held}", "",
                  "| candidate | n train | n test | CDM x (m) | FDM x (m) | CVM x (m/s) | CVM x on s | CDM x+y | FDM x+y | "
                  "CVM x+y | chained CoM x (m) | chained FDM x (m) | goals met |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
                  f"| paper's Table I (random split of one day) | | | {GOAL['cdm']:.4f} | {GOAL['fdm']:.4f} | "
                  f"{GOAL['cvm']:.4f} | | | | | | | |"]
        for e in r["rows"]:
            met = [m.upper() for m in MODELS if e["x"][m] <= GOAL[m]]
            lines.append(f"| {e['candidate']} | {e['n_train']} | {e['n_test']} | " + " | ".join(fmt(e["x"][m]) for m in MODELS)
                         + f" | {fmt(e.get('cvm_x_on_sample_label', e['x']['cvm']))} | "
                         + " | ".join(fmt(e["xy"][m]) for m in MODELS)
                         + f" | {fmt(e['chained']['com_x_m'])} | {fmt(e['chained']['fdm_x_m'])} | {', '.join(met) or 'none'} |")
        lines += ["", "The same models on the held-out rows inside the training day's command range "
                  "(commands above it are extrapolation):", "",
                  "| candidate | n test | CDM x | FDM x | CVM x |", "| --- | ---: | ---: | ---: | ---: |"]
        for e in r["rows"]:
            if e["candidate"].startswith(("sample (default", "sample, mirror", "filtered, w chosen", "filtered (w")):
                i = e["in_range"]
                lines.append(f"| {e['candidate']} | {i['n_test']} | " + " | ".join(fmt(i["x"][m]) for m in MODELS) + " |")
        lines += ["", "The default's held-out x errors per commanded speed (bias = mean error, prediction - actual):", "",
                  "| command (m/s) | n | CDM bias | CDM RMSE | FDM bias | FDM RMSE | CVM bias | CVM RMSE |",
                  "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for c, e in r["default_per_command"].items():
            lines.append(f"| {c} | {e['n']} | " + " | ".join(f"{e[m]['bias']:+.4f} | {e[m]['rmse']:.4f}" for m in MODELS) + " |")
        lines += ["", f"Not leave-one-day-out, for reference: 5-fold contiguous-block cross-validation within the "
                  f"held-out day {held} itself (what that day's own data give this model class):", "",
                  "| definition | n | CDM x | FDM x | CVM x | CVM x on s | chained CoM x |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for k, e in r["own_day_cv"].items():
            lines.append(f"| {k} | {e['n_test']} | " + " | ".join(fmt(e["x"][m]) for m in MODELS)
                         + f" | {fmt(e.get('cvm_x_on_sample_label', e['x']['cvm']))} | {fmt(e['chained']['com_x_m'])} |")
        lines += ["", "One-step-only features (plain least squares on the rows whose previous touchdown is a kept "
                  "sample; no chained figure: the planner has no such input):", "",
                  "| inputs | n train | n test | CDM x | FDM x | CVM x | CV on training day: CDM x | FDM x | CVM x |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for kind, e in r["one_step_only"].items():
            h, c = e["held_out"], e["cv"]
            lines.append(f"| {kind} | {h['n_train']} | {h['n_test']} | " + " | ".join(fmt(h["x"][m]) for m in MODELS)
                         + " | " + " | ".join(fmt(c["x"][m]) for m in MODELS) + " |")
        s = r["selection"]
        lines += ["", f"Selection on the training day (5-fold contiguous blocks), held-out day {held}:", "",
                  f"- ridge penalty ({s['ridge']['criterion']}): chosen "
                  + ", ".join(f"{m.upper()} {a:g}" for m, a in s["ridge"]["chosen"].items()), "",
                  "| alpha | CDM x | FDM x | CVM x | chained CoM x |", "| ---: | ---: | ---: | ---: | ---: |"]
        for a, e in s["ridge"]["grid"].items():
            lines.append(f"| {a} | " + " | ".join(fmt(e["x"][m]) for m in MODELS) + f" | {fmt(e['chained']['com_x_m'])} |")
        lines += ["", f"- inputs ({s['inputs']['criterion']}): chosen **{s['inputs']['chosen']}**", "",
                  "| inputs | CDM x | FDM x | CVM x | chained CoM x |", "| --- | ---: | ---: | ---: | ---: |"]
        for k, e in s["inputs"]["grid"].items():
            lines.append(f"| {k} | " + " | ".join(fmt(e["x"][m]) for m in MODELS) + f" | {fmt(e['chained']['com_x_m'])} |")
        lines += ["", f"- filter weight w ({s['filter_weight']['criterion']}): chosen **{s['filter_weight']['chosen']:g}**", "",
                  "| w | CDM x | FDM x | CVM x (own label) | CVM x on s | chained CoM x |",
                  "| ---: | ---: | ---: | ---: | ---: | ---: |"]
        for w, e in s["filter_weight"]["grid"].items():
            lines.append(f"| {w} | " + " | ".join(fmt(e["x"][m]) for m in MODELS)
                         + f" | {fmt(e['cvm_x_on_sample_label'])} | {fmt(e['chained']['com_x_m'])} |")
        lines.append("")
    lines += ["## Rows kept and dropped per reason, per day and file", "",
              "| day | definition | file | rows | kept | " + " | ".join(importer.REASONS) + " |",
              "| --- | --- | --- | ---: | ---: |" + " ---: |" * len(importer.REASONS)]
    for day, d in doc["drops"].items():
        for definition in ("sample", "step", f"filtered:{doc['weights'][0]:g}"):
            for f, c in d[definition].items():
                label = {"step": "sample, turn rule step"}.get(definition, definition)
                lines.append(f"| {day} | {label} | {f} | {c['rows']} | {c['kept']} | "
                             + " | ".join(str(c["dropped"][x]) for x in importer.REASONS) + " |")
    lines += ["", "(every `filtered` weight keeps the same rows: the rules read the same rows for any w.)", "",
              "What the turn-on-the-spot rule (turn rule span, velocity sample) drops, per day:", "",
              "| day | dropped | command 0 at t | command > 0 at t | own step t -> t+1 turns | only a history step turns |",
              "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for day, d in doc["drops"].items():
        b = d["turn_on_the_spot_breakdown"]
        lines.append(f"| {day} | {b['dropped']} | {b['command_zero_at_t']} | {b['command_nonzero_at_t']} | "
                     f"{b['own_step_turns']} | {b['only_history_turns']} |")
    lines += ["", "Their labels beside those of the kept rows commanded 0.0 m/s (RMS per step; the swinging feet's x "
              "displacement in the heading frame at t):", "",
              "| day | rows | n | CoM dx (m) | CoM dyaw (rad) | swing feet dx (m) |", "| --- | --- | ---: | ---: | ---: | ---: |"]
    for day, d in doc["drops"].items():
        b = d["turn_on_the_spot_breakdown"]
        for key, label in (("rms_dropped", "dropped as turn on the spot"), ("rms_kept_command_zero", "kept, command 0.0")):
            r = b[key]
            lines.append(f"| {day} | {label} | {r['n']} | {r['com_dx_m']:.4f} | {r['com_dyaw_rad']:.4f} | {r['swing_foot_dx_m']:.4f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--logs", required=True, metavar="LOGS", help="folder holding the three real logs")
    parser.add_argument("--out", default=OUT, help=f"output path without extension (default {OUT})")
    args = parser.parse_args(argv)
    missing = labels.missing_log(args.logs)
    if missing:
        print(f"error: {missing}: no such file", file=sys.stderr)
        return 2
    doc = run(args.logs)
    command = "python analysis/real_day_transfer.py --logs LOGS"
    doc["command"] = command
    write_json_atomic(args.out + ".json", doc)
    md = markdown(doc, command)
    write_text_atomic(args.out + ".md", md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
