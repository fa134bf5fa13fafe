"""The real Aliengo's velocity response to forward command steps: first-order lag, gain, acceleration limit.

Usage (from the repository root):
  python analysis/response_model.py --logs DIR [--surrogate-data data/surrogate] [--surrogate-models models/motion/surrogate]
DIR holds the three raw log files of the real Aliengo (not shipped with quadstep: see
data/README.md, "The real Aliengo's logs").
writes analysis/results/response_model_real.md and .json and
analysis/figures/response_model/real_step_response.png.

Signal: the step-average forward speed s_k = (CoM displacement along the heading from
touchdown k to k+1) / (time between them), from the raw logs (odometry x-y differences,
quaternion heading). It is far less noisy than the velocity logged at a touchdown.
Steps that turn on the spot (|heading change| > 0.03 rad with no yaw command) and steps
across session breaks are left out of the error but the commands are followed through them.

Two fits, on the 2023-02-05 files (training day), checked on 2023-01-31 (test day):
1. Per step (discrete): s_k = a s_(k-1) + b u_k, u_k the command sent at touchdown k.
   Fraction of the remaining error closed per step alpha = 1 - a; steady-state gain K = b / alpha;
   equivalent time constant tau = -T / ln(a) with T the mean step time.
2. Continuous, in the surrogate's form (ControllerConfig.response_time_constant_s and
   response_acceleration_limit): a reference r follows the command through a first-order lag
   tau, its rate limited to a_max; the robot's velocity is K r; s_k is the mean of K r over the step.
   Grid search over (tau, a_max), K by least squares; rows simulated from each session's start.
"""

import os
import sys

import numpy as np

from quadstep.files import write_json_atomic, write_text_atomic
from quadstep.motion_models.importers.aliengo_footsteps import (DEFAULT_TURN_THRESHOLD_RAD, SESSION_GAP_S,
                                                                _yaw_and_rotation, parse_line)

TRAIN = ["2023-02-05-transitions.csv", "2023-02-05-steady.csv"]
TEST = ["2023-01-31-steady.csv"]
OUT = "analysis/results/response_model_real"
FIGURE = "analysis/figures/response_model/real_step_response.png"
SIM_DT_S = 0.01
SKIP_STEPS = 3              # steps after a session start left out of the continuous fit (unknown initial state)
# The surrogate's first defaults, before this fit made them 0.1 s and 3 m/s^2.
SURROGATE_DEFAULTS = {"response_time_constant_s": 0.4, "response_acceleration_limit_vx_mps2": 1.0}


def load_sessions(paths):
    """Per session: times (n,), command vx (n,), step speed s (n-1,), valid step mask (n-1,)."""
    sessions = []
    for path in paths:
        with open(path) as f:
            rows = [parse_line(line) for line in f if line.strip()]
        rows = [r for r in rows if r is not None]
        A = np.array([r[0] for r in rows])
        t = A[:, 0]
        yaw, _ = _yaw_and_rotation(A[:, 39:43])
        breaks = np.flatnonzero(np.diff(t) > SESSION_GAP_S) + 1
        for idx in np.split(np.arange(len(t)), breaks):
            if len(idx) < SKIP_STEPS + 3:
                continue
            ts, p, y, u = t[idx], A[idx, 16:18], yaw[idx], A[idx, 1]
            dp = np.diff(p, axis=0)
            c, s_ = np.cos(y[:-1]), np.sin(y[:-1])
            along = c * dp[:, 0] + s_ * dp[:, 1]
            dt = np.diff(ts)
            dyaw = np.abs((np.diff(y) + np.pi) % (2 * np.pi) - np.pi)
            valid = ~((np.abs(A[idx[:-1], 3]) < 1e-6) & (dyaw > DEFAULT_TURN_THRESHOLD_RAD))
            sessions.append({"file": os.path.basename(path), "t": ts, "u": u, "s": along / dt, "valid": valid})
    return sessions


def fit_discrete(sessions):
    """Least squares s_k = a s_(k-1) + b u_k over consecutive valid steps."""
    X, Y, T = [], [], []
    for s in sessions:
        ok = s["valid"][1:] & s["valid"][:-1]
        X.append(np.stack([s["s"][:-1][ok], s["u"][1:-1][ok]], 1))
        Y.append(s["s"][1:][ok])
        T.append(np.diff(s["t"]))
    X, Y = np.concatenate(X), np.concatenate(Y)
    (a, b), *_ = np.linalg.lstsq(X, Y, rcond=None)
    step_s = float(np.mean(np.concatenate(T)))
    alpha = 1 - a
    resid = Y - X @ np.array([a, b])
    return {"a": float(a), "b": float(b), "alpha_per_step": float(alpha), "gain": float(b / alpha),
            "mean_step_s": step_s, "tau_equivalent_s": float(-step_s / np.log(a)),
            "rmse_mps": float(np.sqrt(np.mean(resid ** 2))), "n": int(len(Y))}


def simulate_reference(session, tau_s, a_max):
    """Mean over each step of the lagged, rate-limited reference r (gain 1); tau_s, a_max scalars
    or equal-length arrays (many models at once) -> (n_steps,) or (m, n_steps)."""
    taus, limits = np.broadcast_arrays(np.atleast_1d(np.asarray(tau_s, float)), np.atleast_1d(np.asarray(a_max, float)))
    t, u = session["t"], session["u"]
    grid = np.arange(t[0], t[-1], SIM_DT_S)
    k = np.searchsorted(t, grid, side="right") - 1
    decay = 1 - np.exp(-SIM_DT_S / taus)
    step_limit = limits * SIM_DT_S
    value = np.full(taus.shape, u[0])
    sums = np.zeros((len(taus), len(t) - 1))
    for i, target in zip(k, u[k]):
        value = value + np.clip(decay * (target - value), -step_limit, step_limit)
        sums[:, i] += value
    counts = np.bincount(k, minlength=len(t) - 1)[: len(t) - 1]
    out = sums / np.maximum(counts, 1)
    return out[0] if np.ndim(tau_s) == 0 and np.ndim(a_max) == 0 else out


def fit_continuous(sessions, taus, a_maxes):
    """Grid search; returns the best (tau, a_max, gain, rmse) and every row of the grid."""
    T, L = np.meshgrid(np.asarray(taus, float), np.asarray(a_maxes, float), indexing="ij")
    T, L = T.ravel(), L.ravel()
    rs, ss = [], []
    for s in sessions:
        m = s["valid"].copy()
        m[:SKIP_STEPS] = False
        rs.append(simulate_reference(s, T, L)[:, m])
        ss.append(s["s"][m])
    r, s_ = np.concatenate(rs, axis=1), np.concatenate(ss)
    gain = (r @ s_) / np.einsum("ij,ij->i", r, r)
    rmse = np.sqrt(np.mean((gain[:, None] * r - s_) ** 2, axis=1))
    table = [(float(a), float(b), float(g), float(e)) for a, b, g, e in zip(T, L, gain, rmse)]
    return table[int(np.argmin(rmse))], table


def continuous_rmse(sessions, tau, a_max, gain):
    errs = []
    for s in sessions:
        m = s["valid"].copy()
        m[:SKIP_STEPS] = False
        errs.append(gain * simulate_reference(s, tau, a_max)[m] - s["s"][m])
    e = np.concatenate(errs)
    return float(np.sqrt(np.mean(e ** 2)))


def step_responses(sessions, pairs, before=2, after=3):
    """Mean measured s around each command change u0 -> u1 (aligned: step 0 = first step under u1)."""
    out = {}
    for u0, u1 in pairs:
        segments = []
        for s in sessions:
            change = np.flatnonzero((np.abs(s["u"][:-1] - u0) < 1e-6) & (np.abs(s["u"][1:] - u1) < 1e-6)) + 1
            for c in change:
                lo, hi = c - before, c + after
                if lo < 0 or hi > len(s["s"]) or not s["valid"][lo:hi].all():
                    continue
                if not (np.all(np.abs(s["u"][lo:c] - u0) < 1e-6) and np.all(np.abs(s["u"][c:hi] - u1) < 1e-6)):
                    continue
                segments.append((s, c))
        out[(u0, u1)] = segments
    return out


def sessions_from_dataset(data):
    """`load_sessions`-like chains of consecutive samples (t+dt equals the next t) of a quadstep dataset."""
    sessions = []
    for run in np.unique(data.run_id):
        idx = np.flatnonzero(data.run_id == run)
        idx = idx[np.argsort(data.time_s[idx])]
        t, dt = data.time_s[idx], data.dt_s[idx]
        breaks = np.flatnonzero(np.abs(t[:-1] + dt[:-1] - t[1:]) > 1e-6) + 1
        for chain in np.split(idx, breaks):
            if len(chain) < SKIP_STEPS + 3:
                continue
            tt = np.append(data.time_s[chain], data.time_s[chain[-1]] + data.dt_s[chain[-1]])
            u = np.append(data.v_ref[chain, 0], data.v_ref[chain[-1], 0])
            speed = data.com_displacement_B[chain, 0] / data.dt_s[chain]
            sessions.append({"file": str(run), "t": tt, "u": u, "s": speed, "valid": np.ones(len(chain), bool)})
    return sessions


def surrogate_comparison(surrogate_dir, surrogate_models, real_models, real_test, pairs):
    """Response fit of the surrogate's data and the cross-prediction scores (None when data is missing)."""
    from quadstep.motion_models import MotionModelSet, read_dataset
    from quadstep.motion_models.score import score
    if not os.path.isfile(os.path.join(surrogate_dir, "meta.json")):
        return None
    data = read_dataset(surrogate_dir)
    sessions = sessions_from_dataset(data)
    out = {"dataset": surrogate_dir, "sha256": data.sha256, "n": len(data),
           "discrete_per_step": fit_discrete(sessions),
           "real_models_on_surrogate_data": score(MotionModelSet.load(real_models), data)}
    if os.path.isfile(os.path.join(surrogate_models, "meta.json")):
        out["surrogate_models_on_real_test_day"] = score(MotionModelSet.load(surrogate_models), read_dataset(real_test))
    out["responses"] = step_responses(sessions, pairs)
    return out


def main(argv=None):
    import argparse
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--logs", required=True, metavar="DIR",
                        help="folder with the raw logs " + ", ".join(TRAIN + TEST) + " (see data/README.md)")
    parser.add_argument("--surrogate-data", default="data/surrogate",
                        help="the surrogate's dataset (quadstep collect); skipped when missing")
    parser.add_argument("--surrogate-models", default="models/motion/surrogate")
    parser.add_argument("--out", default=OUT, help="output path without extension")
    parser.add_argument("--figure", default=FIGURE)
    args = parser.parse_args(argv)
    out_path, figure_path = args.out, args.figure
    missing = [f for f in TRAIN + TEST if not os.path.isfile(os.path.join(args.logs, f))]
    if missing:
        parser.error(f"--logs {args.logs}: missing {', '.join(missing)} (see data/README.md)")
    train = load_sessions([os.path.join(args.logs, f) for f in TRAIN])
    test = load_sessions([os.path.join(args.logs, f) for f in TEST])
    discrete_train, discrete_test = fit_discrete(train), fit_discrete(test)
    taus = np.round(np.arange(0.05, 1.01, 0.025), 3)
    a_maxes = [0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0, 1e9]
    (tau, a_max, gain, rmse), table = fit_continuous(train, taus, a_maxes)
    lag_only = min((row for row in table if row[1] == 1e9), key=lambda row: row[3])
    defaults_gain = min((row for row in table if np.isclose(row[0], 0.4) and row[1] == 1.0), key=lambda row: row[3])
    test_rmse = continuous_rmse(test, tau, a_max, gain)
    test_rmse_defaults = continuous_rmse(test, 0.4, 1.0, defaults_gain[2])
    test_rmse_lag_only = continuous_rmse(test, lag_only[0], 1e9, lag_only[2])
    # steady-state gain: s over command when the same command was held for >= 4 steps
    steady = []
    for s in train + test:
        for k in range(4, len(s["s"])):
            if s["valid"][k] and np.all(np.abs(s["u"][k - 2:k + 1] - s["u"][k]) < 1e-6) and s["u"][k] >= 0.1:
                steady.append((s["u"][k], s["s"][k], s["file"]))
    files = np.array([x[2] for x in steady])
    steady = np.array([x[:2] for x in steady], float)
    steady_gain = {f"{c:g}": float(np.mean(steady[steady[:, 0] == c, 1]) / c) for c in np.unique(steady[:, 0])}
    steady_gain_file = {f: float(steady[files == f, 1].sum() / steady[files == f, 0].sum()) for f in TRAIN + TEST}

    pairs = [(0.2, 0.6), (0.6, 0.2), (0.1, 1.0), (1.0, 0.1), (0.3, 0.8), (0.8, 0.3)]
    responses = step_responses(train, pairs)
    surrogate = surrogate_comparison(args.surrogate_data, args.surrogate_models, "models/motion/aliengo_real",
                                     "data/aliengo_real/test", pairs)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    steps = {}
    for ax, (u0, u1) in zip(axes.T.ravel(), pairs):
        segs = responses[(u0, u1)]
        ks = np.arange(-2, 3)
        if segs:
            meas = np.array([s["s"][c - 2:c + 3] for s, c in segs])
            model = np.array([gain * simulate_reference(s, tau, a_max)[c - 2:c + 3] for s, c in segs])
            dflt = np.array([defaults_gain[2] * simulate_reference(s, 0.4, 1.0)[c - 2:c + 3] for s, c in segs])
            ax.plot(ks, meas.T, color="0.8", lw=0.6)
            ax.plot(ks, meas.mean(0), "ko-", ms=4, label=f"real, mean of {len(segs)}")
            ax.plot(ks, model.mean(0), "b^--", ms=4, label=f"fit: tau {tau:.3g} s, a_max {a_max:g}, K {gain:.3f}")
            ax.plot(ks, dflt.mean(0), "rs:", ms=3, label=f"lag model with the surrogate's first defaults (tau 0.4 s, a_max 1.0), K {defaults_gain[2]:.3f}")
            if surrogate and surrogate["responses"][(u0, u1)]:
                sur = np.array([x["s"][c - 2:c + 3] for x, c in surrogate["responses"][(u0, u1)]])
                ax.plot(ks, sur.mean(0), "mD-", ms=4, label=f"surrogate (quadstep collect), mean of {len(sur)}")
            start = meas.mean(0)[:2].mean()
            fraction = (meas.mean(0) - start) / (meas.mean(0)[-1] - start)
            steps[f"{u0:g}->{u1:g}"] = {"n": len(segs), "fraction_of_change_by_step_2": fraction[2:].round(3).tolist()}
        ax.axhline(u1, color="g", lw=0.8, ls="-.")
        ax.axvline(-0.5, color="k", lw=0.5)
        ax.set_title(f"command {u0:g} -> {u1:g} m/s at step 0")
        ax.set_ylabel("step-average speed (m/s)")
        ax.grid(alpha=0.3)
    for ax in axes.ravel():
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    for ax in axes[-1]:
        ax.set_xlabel("footstep after the command change")
    fig.suptitle("real Aliengo (2023-02-05): forward speed response to command steps")
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(figure_path)), exist_ok=True)
    fig.savefig(figure_path, dpi=110)
    plt.close(fig)

    result = {"signal": "step-average forward speed (odometry displacement along the heading / step time)",
              "discrete_per_step": {"train_2023_02_05": discrete_train, "test_2023_01_31": discrete_test},
              "continuous_fit_train": {"tau_s": float(tau), "acceleration_limit_mps2": (None if a_max >= 1e9 else float(a_max)),
                                       "gain": gain, "rmse_train_mps": rmse, "rmse_test_mps": test_rmse},
              "lag_only_fit_train": {"tau_s": float(lag_only[0]), "gain": lag_only[2], "rmse_train_mps": lag_only[3],
                                     "rmse_test_mps": test_rmse_lag_only},
              "surrogate_defaults": dict(SURROGATE_DEFAULTS, gain_fitted=defaults_gain[2],
                                         rmse_train_mps=defaults_gain[3], rmse_test_mps=test_rmse_defaults),
              "steady_state_gain_by_command": steady_gain, "steady_state_gain_by_file": steady_gain_file,
              "step_responses_train": steps}
    if surrogate:
        result["surrogate"] = {k: v for k, v in surrogate.items() if k != "responses"}
    write_json_atomic(out_path + ".json", result)
    d = discrete_train
    best_a = "none (pure lag)" if a_max >= 1e9 else f"{a_max:g} m/s^2"
    if surrogate:
        sd = surrogate["discrete_per_step"]
        rs = surrogate["real_models_on_surrogate_data"]
        lines = [f"## The surrogate against the real robot ({surrogate['dataset']}, {surrogate['n']} samples)", "",
                 f"- Per-step response of the surrogate: alpha = {sd['alpha_per_step']:.3f}, K = {sd['gain']:.3f} "
                 f"(real: alpha {d['alpha_per_step']:.3f}, K {d['gain']:.3f}); its mean step response is in the figure.",
                 f"- Real-robot models scoring the surrogate's data: CDM {rs['rmse']['cdm']:.4f} m, FDM {rs['rmse']['fdm']:.4f} m, "
                 f"CVM {rs['rmse']['cvm']:.4f} m/s (RMSE, n={rs['n']})."]
        if "surrogate_models_on_real_test_day" in surrogate:
            sr = surrogate["surrogate_models_on_real_test_day"]
            lines.append(f"- Surrogate models scoring the real test day: CDM {sr['rmse']['cdm']:.4f} m, FDM {sr['rmse']['fdm']:.4f} m, "
                         f"CVM {sr['rmse']['cvm']:.4f} m/s (RMSE, n={sr['n']}).")
        else:
            lines.append(f"- Surrogate models scoring the real data: pending ({args.surrogate_models} does not exist yet).")
        surrogate_section = "\n".join(lines)
    else:
        surrogate_section = (
            "## Pending (needs the controller surrogate's dataset)\n"
            f"{args.surrogate_data} does not exist yet. Once `quadstep collect` has written it (and `quadstep fit` "
            f"{args.surrogate_models}), rerunning this script adds the surrogate's step response to the figure, "
            "its per-step fit, and the cross-prediction: real-robot models scoring surrogate data and surrogate "
            "models scoring the real test day (the same numbers as `quadstep score --models models/motion/aliengo_real "
            "--data data/surrogate` and `quadstep score --models models/motion/surrogate --data data/aliengo_real/test`).")
    md = f"""# Response model of the real Aliengo (forward speed), for the controller surrogate

Produced by `python analysis/response_model.py --logs DIR` (DIR: the raw logs; figure: `{figure_path}`, numbers: `{out_path}.json`).
Signal: the step-average forward speed (odometry displacement along the heading between two
touchdowns, over the step time); turns on the spot are left out of the error, session breaks
restart the simulation. Fitted on the 2023-02-05 files, checked on 2023-01-31.

## Constants

| model | constants | RMSE train (m/s) | RMSE test day (m/s) |
| --- | --- | ---: | ---: |
| per step: s_k = a s_(k-1) + b u_k | alpha = {d['alpha_per_step']:.3f} of the remaining error closed per step, gain K = {d['gain']:.3f} (tau equivalent {d['tau_equivalent_s']:.3f} s at T = {d['mean_step_s']:.3f} s) | {d['rmse_mps']:.4f} | (refit on the test day: alpha {discrete_test['alpha_per_step']:.3f}, K {discrete_test['gain']:.3f}, RMSE {discrete_test['rmse_mps']:.4f}) |
| continuous lag + acceleration limit (surrogate's form), best fit | tau = {tau:.3g} s, acceleration limit {best_a}, K = {gain:.3f} | {rmse:.4f} | {test_rmse:.4f} |
| continuous lag only | tau = {lag_only[0]:.3g} s, K = {lag_only[2]:.3f} | {lag_only[3]:.4f} | {test_rmse_lag_only:.4f} |
| surrogate's first defaults (before this fit) | tau = 0.4 s, limit 1.0 m/s^2 (K fitted: {defaults_gain[2]:.3f}) | {defaults_gain[3]:.4f} | {test_rmse_defaults:.4f} |

Steady-state gain (step-average speed / command, the same command for the last 3 steps), by command:
{", ".join(f"{c} m/s: {g:.3f}" for c, g in steady_gain.items())}; by file (sum of speeds / sum of commands):
{", ".join(f"{f}: {g:.3f}" for f, g in steady_gain_file.items())}.

Fraction of the change (from the speed before it to the speed at step 2) reached at steps 0, 1, 2 after a command change (mean real response, training day):
{"; ".join(f"{k} (n={v['n']}): {', '.join(f'{x:.2f}' for x in v['fraction_of_change_by_step_2'])}" for k, v in steps.items())}.

## Reading
- After a command change the real controller covers about half to two thirds of the change in the
  first footstep's mean speed (per-step fit: alpha = {d['alpha_per_step']:.2f}) and all of it by the second
  (it overshoots at the second step by a few to 15 % of the change, in both directions, which no
  first-order lag shows): it takes more than one step, as the paper says, but not many.
  As a continuous lag that is tau = {tau:.3g} s (with an acceleration limit of {best_a}); the surrogate's
  first tau = 0.4 s and 1.0 m/s^2 were about three times too slow (RMSE {defaults_gain[3]:.3f} against {rmse:.3f} m/s).
- Steady-state gain: {min(steady_gain.values()):.2f}-{max(steady_gain.values()):.2f} of the command, rising with speed
  (0.1 m/s: {steady_gain.get('0.1', float('nan')):.2f}; 0.6-1.0 m/s: about 0.96), and differing between days
  ({", ".join(f"{g:.3f}" for g in steady_gain_file.values())} for the three files): the logs' README's "about 0.95".
  The fits' single gain K = {gain:.3f} is weighted by the fast steps.
- Surrogate defaults taken from this fit: `response_time_constant_s = {tau:.3g}`, vx acceleration
  limit {best_a}. A velocity gain of about 0.95 (`ControllerConfig.command_gain`) would reproduce the
  real robot's steady under-tracking; it stays 1 by default, so that the surrogate tracks the
  commands that the issue's checks ask of it.

{surrogate_section}
"""
    write_text_atomic(out_path + ".md", md)
    print(md)


if __name__ == "__main__":
    sys.exit(main())
