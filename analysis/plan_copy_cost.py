"""What Plan.__deepcopy__ (returning the immutable plan itself) saves in closed loop.

    .venv/bin/python analysis/plan_copy_cost.py

Counts the Plan copies Drake makes in one scenario_1 run (truth map, N = 5: it deep-copies
the planner's abstract state at every stance poll) and times copy.deepcopy of that run's
last plan with and without __deepcopy__. Prints the figures.
"""

import copy
import time

from quadstep.evaluation.runs import RunTraversal
from quadstep.motion_models import MotionModelSet, default_model_set_dir
from quadstep.planning import plan as plan_module
from quadstep.scenario import LoadScenario


def main():
    copies = [0]
    own = plan_module.Plan.__deepcopy__

    def counting(self, memo):
        copies[0] += 1
        return own(self, memo)

    plan_module.Plan.__deepcopy__ = counting
    outcome = RunTraversal(LoadScenario(None, "scenario_1"), "scenario_1", map_source="truth",
                           models=MotionModelSet.load(default_model_set_dir()), keep_plans=True)
    plan = max(outcome.plans, key=lambda p: p.depth)   # a full-horizon plan
    del plan_module.Plan.__deepcopy__
    t0 = time.perf_counter()
    for _ in range(1000):
        copy.deepcopy(plan)
    full_copy_us = (time.perf_counter() - t0) * 1e3
    plan_module.Plan.__deepcopy__ = own
    print(f"{copies[0]} Plan copies in {outcome.result['sim_time_s']:.2f} s simulated "
          f"({outcome.result['wall_time_s']:.2f} s wall); a deep copy of a {plan.depth}-step "
          f"plan without __deepcopy__: {full_copy_us:.0f} us, i.e. "
          f"{copies[0] * full_copy_us / 1e6:.3f} s of the run")


if __name__ == "__main__":
    main()
