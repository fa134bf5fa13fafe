"""How steady the surrogate's trot is under each of issue 14's controller behaviours:
analysis/results/trot_steadiness.md.

    .venv/bin/python analysis/trot_steadiness.py

One data-collection episode on open ground (forward commands 0.3, 1.0, 0.2, 0.8 m/s, 2.5 s
each, seed 3; evaluation/collect.RunEpisode, the protocol's own runner) per controller
variant: the committed defaults, the same with the forces clipped into the friction cone
afterwards (force_distribution_friction_cone off), and with late-contact handling
(late_descent_speed_mps) and the bounded force distribution (force_distribution_bounded) each
set back to what they were before. For each held command: the footstep-to-footstep spread
(standard deviation) of the swing feet's displacement and of the CoM's forward speed, over
footsteps whose command was held for the two footsteps before, both diagonals together. It
explains Table I's change with the bounded distribution; the friction cone's is not a smaller
spread (analysis/README.md).
"""

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
COMMANDS_MPS = (0.3, 1.0, 0.2, 0.8)
HOLD_S = 2.5
BEFORE = {"force_distribution_bounded": False, "late_descent_speed_mps": 0.3,
          "force_distribution_friction_cone": False}
VARIANTS = (
    ("before issue 14 (clipped forces, late descent 0.3 m/s)", BEFORE),
    ("bounded force distribution only", {**BEFORE, "force_distribution_bounded": True}),
    ("late-contact handling only (0.9 m/s)", {**BEFORE, "late_descent_speed_mps": 0.9}),
    ("both, the forces clipped into the friction cone", {"force_distribution_friction_cone": False}),
    ("the defaults (both, the forces solved inside the friction cone)", {}),
)


def spread(changes):
    from quadstep.evaluation.collect import Episode, RunEpisode
    from quadstep.scenario import OpenGroundScenario
    scenario = OpenGroundScenario()
    for key, value in changes.items():
        setattr(scenario.controller, key, value)
    episode = Episode("steadiness", "transitions",
                      np.array([[v, 0.0, 0.0] for v in COMMANDS_MPS]),
                      np.full(len(COMMANDS_MPS), HOLD_S), seed=3)
    samples, _ = RunEpisode(episode, scenario)
    command = samples["v_ref_vx_mps"]
    held = np.r_[False, False, (command[2:] == command[1:-1]) & (command[2:] == command[:-2])]
    rows = {}
    for v in COMMANDS_MPS:
        m = held & np.isclose(command, v)
        rows[v] = (1000 * samples["swing_foot_dx_m"][m].std(),
                   1000 * samples["v_com_vx_mps"][m].std(), int(m.sum()))
    return rows


def main() -> int:
    lines = ["# The surrogate's trot: footstep-to-footstep spread under each controller behaviour",
             "", "Made by `.venv/bin/python analysis/trot_steadiness.py` (see its docstring). "
             "Each cell: spread of the swing feet's x displacement (mm) / of the CoM's forward "
             "speed (mm/s), over n footsteps.", "",
             "| controller | " + " | ".join(f"{v} m/s" for v in COMMANDS_MPS) + " |",
             "| --- |" + " --- |" * len(COMMANDS_MPS)]
    for label, changes in VARIANTS:
        rows = spread(changes)
        lines.append(f"| {label} | " + " | ".join(
            f"{dx:.1f} / {dv:.1f} (n={n})" for dx, dv, n in rows.values()) + " |")
        print(lines[-1], flush=True)
    os.makedirs(RESULTS, exist_ok=True)
    with open(os.path.join(RESULTS, "trot_steadiness.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
