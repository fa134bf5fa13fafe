"""The A* planner core on synthetic models and costmaps whose answers are known by hand."""

import dataclasses as dc
import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from quadstep.errors import UsageError
from quadstep.motion_models import MotionModelSet
from quadstep.perception.costmap import distance_to_unsafe_m
from quadstep.perception.grid import FootCostmap, GridGeometry
from quadstep.planning import DIAGONAL_FEET, PlannerState, astar_plan, make_action_set
from quadstep.planning.astar import AStarPlanner
from quadstep.scenario import FootholdRulesConfig, PlannerConfig

STEP_S = 0.3
# Feet relative to the CoM (FL, FR, RL, RR), about Aliengo's.
FEET = np.array([[0.25, 0.13], [0.25, -0.13], [-0.25, 0.13], [-0.25, -0.13]])


def linear_models(momentum: float = 0.0) -> MotionModelSet:
    """Per footstep the CoM moves STEP_S * v and the swing feet 2 STEP_S * v, where
    v = momentum * v_com + (1 - momentum) * v_ref is also the next CoM velocity."""
    def rows(n_out, scale):
        coef = np.zeros((n_out, 20))
        for i in range(n_out):
            coef[i, i] = scale * momentum          # v_com
            coef[i, 6 + i] = scale * (1 - momentum)  # v_ref
        return coef, np.zeros(n_out)
    return MotionModelSet.from_coefficients(rows(3, STEP_S), rows(2, 2 * STEP_S), rows(3, 1.0))


def costmap(unsafe_fn, x_range=(-1.0, 4.0), y_range=(-0.6, 0.6), resolution=0.01,
            height_fn=None):
    """A FootCostmap with unsafe_fn(x, y) -> bool at the cell centres, at the heights
    height_fn(x, y) (default flat at 0)."""
    nx = int(round((x_range[1] - x_range[0]) / resolution)) + 1
    ny = int(round((y_range[1] - y_range[0]) / resolution)) + 1
    geometry = GridGeometry((x_range[0], y_range[0]), resolution, (nx, ny))
    centres = geometry.cell_centers()
    unsafe = np.asarray(unsafe_fn(centres[..., 0], centres[..., 1]), bool)
    heights = (np.zeros((nx, ny)) if height_fn is None
               else np.asarray(height_fn(centres[..., 0], centres[..., 1]), float))
    return FootCostmap(geometry, heights, np.ones((nx, ny), bool), unsafe,
                       distance_to_unsafe_m(unsafe, resolution))


def Config(**fields) -> PlannerConfig:
    """A PlannerConfig without a time budget (results must not depend on the machine), with
    the paper's action set (forward speeds 0.0-1.0 m/s) unless `fields` say otherwise: the
    known answers below are worked out for it."""
    return PlannerConfig(**{"time_budget_s": 10.0, "forward_speed_min_mps": 0.0,
                            "lateral_speeds_mps": [], **fields})


def with_rules(config, **rules) -> PlannerConfig:
    """`config` with some of its foothold rules replaced."""
    return dc.replace(config, foothold_rules=dc.replace(config.foothold_rules, **rules))


def corridor(x, y):
    return np.abs(y) > 0.5


def start_state(x=0.0, y=0.0, yaw=0.0, speed=1.0, swing=0):
    v = [speed, 0.0, 0.0]
    return PlannerState.from_feet_rel_B([x, y], yaw, FEET, v_com_B=v, v_com_prev_B=v, v_ref=v,
                                        v_ref_prev=v, next_swing_diagonal=swing)


def clearance_of(costmap_, footholds):
    q = costmap_.query(np.asarray(footholds).reshape(-1, 2))
    return np.where(q.known & ~q.unsafe, q.distance_m, -1.0)


def test_straight_corridor_goes_straight_at_top_speed():
    models = linear_models()
    plan = astar_plan(start_state(), (3.0, 0.0), models, costmap(corridor), Config(horizon=5))
    assert plan.status == "horizon"
    assert_allclose(plan.commands, [[1.0, 0.0, 0.0]] * 5)
    assert_allclose(plan.com_poses_W[:, 0], STEP_S * np.arange(1, 6), atol=1e-12)
    assert_allclose(plan.com_poses_W[:, 1:], 0.0, atol=1e-12)
    # Diagonal 0 (FL, RR) then 1 (FR, RL), alternating; each swing moves a foot 0.6 m.
    assert_allclose(plan.swing_diagonals, [0, 1, 0, 1, 0])
    assert_allclose(plan.footholds_W[0], [[0.85, 0.13], [0.35, -0.13]], atol=1e-12)
    assert_allclose(plan.footholds_W[1], [[0.85, -0.13], [0.35, 0.13]], atol=1e-12)
    assert_allclose(plan.step_costs, 1.0)   # 0.37 m from the walls: no foot term
    assert plan.first_step_cost == 1.0
    assert plan.expansions == 5
    assert_allclose(plan.cost, 5.0 + 100.0 * (3.0 - 1.5), atol=1e-9)


def test_heading_rotates_base_frame_displacements_into_the_world():
    models = linear_models()
    along_y = costmap(lambda x, y: np.abs(x) > 0.5, x_range=(-0.6, 0.6), y_range=(-1.0, 4.0))
    plan = astar_plan(start_state(yaw=math.pi / 2), (0.0, 3.0), models, along_y,
                      Config(horizon=3))
    assert_allclose(plan.commands[:, 0], 1.0)
    assert_allclose(plan.com_poses_W[:, :2], [[0, 0.3], [0, 0.6], [0, 0.9]], atol=1e-12)
    # FL is at base (0.25, 0.13): world (-0.13, 0.25), then moves 0.6 along +y.
    assert_allclose(plan.footholds_W[0, 0], [-0.13, 0.85], atol=1e-12)


def test_gap_forces_a_speed_change_and_the_footholds_avoid_it():
    gap = lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90))  # noqa: E731
    cm = costmap(gap)
    models = linear_models()
    config = Config(horizon=5)
    # At constant 1 m/s the first swing puts FL at x = 0.85: in the gap.
    assert clearance_of(cm, [[0.85, 0.13]])[0] < 0
    plan = astar_plan(start_state(), (3.0, 0.0), models, cm, config)
    assert plan.status == "horizon"
    assert plan.commands[0, 0] < 1.0
    assert np.all(clearance_of(cm, plan.footholds_W) >= config.min_foot_clearance_m)
    # And the plan carries the CoM across the gap (it does not stop before it).
    assert plan.com_poses_W[-1, 0] > 1.0


def test_without_a_heuristic_the_foot_term_picks_the_widest_margin():
    # Goal weight 0 and one footstep: f is the step cost plus the foot term alone, so the
    # plan takes the safe action whose swing pair keeps the most margin (up to d_max) from
    # the gap. The answer by hand: every action's footholds (x + 2 * STEP_S * v).
    # The gap lies 7 cm ahead of the swing pair's front foot: a stop keeps 7 cm, faster
    # steps land in it or clear it by up to d_max (the first row, 0, is not the answer).
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.32) & (x <= 0.42)))
    config = Config(horizon=1, goal_weight_per_m=0.0)
    start = start_state(speed=0.5)
    plan = astar_plan(start, (3.0, 0.0), linear_models(), cm, config, d_max_m=0.12)
    pair = start.feet_W[DIAGONAL_FEET[start.next_swing_diagonal]]
    margins = {}
    for v in np.round(np.arange(0.0, 1.01, 0.1), 9):
        d = clearance_of(cm, pair + [2 * STEP_S * v, 0.0])
        if np.all(d >= config.min_foot_clearance_m):
            margins[v] = np.minimum(d, 0.12).sum()
    best = max(margins.values())
    assert len(margins) > 3 and min(margins.values()) < best   # the term has a choice
    assert margins[plan.commands[0, 0]] == pytest.approx(best)
    assert margins[0.0] < best


def test_wall_within_reach_of_every_command_returns_a_stop():
    # With momentum the swing feet move 0.3 m even when 0 is commanded at 1 m/s:
    # FL lands in [0.55, 0.85] whatever the command, all inside the wall.
    wall = lambda x, y: corridor(x, y) | ((x >= 0.30) & (x <= 1.20))  # noqa: E731
    plan = astar_plan(start_state(), (3.0, 0.0), linear_models(momentum=0.5),
                      costmap(wall), Config(horizon=5))
    assert plan.status == "no_safe_step"
    assert plan.depth == 0
    assert_allclose(plan.first_command, np.zeros(3))


def advance(state: PlannerState, plan) -> PlannerState:
    """The state after the plan's first footstep, as the planner predicted it."""
    feet = state.feet_W.copy()
    feet[list(DIAGONAL_FEET[plan.swing_diagonals[0]])] = plan.footholds_W[0]
    return PlannerState(p_com_W=plan.com_poses_W[0, :2], yaw=plan.com_poses_W[0, 2],
                        v_com_B=plan.com_velocities_B[0], v_com_prev_B=state.v_com_B,
                        v_ref=plan.commands[0], v_ref_prev=state.v_ref, feet_W=feet,
                        next_swing_diagonal=1 - plan.swing_diagonals[0])


def test_receding_horizon_stops_before_a_wall_without_an_unsafe_step():
    # A perfect model with momentum: replanning at every footstep and executing the
    # first command, the robot brakes in time and then steps in place.
    wall = lambda x, y: corridor(x, y) | (x >= 1.20)  # noqa: E731
    cm = costmap(wall)
    models = linear_models(momentum=0.5)
    config = Config(horizon=5)
    state = start_state()
    for _ in range(15):
        plan = astar_plan(state, (3.0, 0.0), models, cm, config)
        assert plan.depth > 0, plan.status
        assert np.all(clearance_of(cm, plan.footholds_W) >= config.min_foot_clearance_m)
        state = advance(state, plan)
    assert state.p_com_W[0] < 1.2
    assert np.all(state.feet_W[:, 0] < 1.2)
    assert abs(state.v_com_B[0]) < 0.2


def test_unreachable_goal_returns_the_best_partial_plan_at_the_horizon():
    # The goal lies inside a wide unsafe band: never reachable; the plan walks towards it.
    band = lambda x, y: corridor(x, y) | (x >= 2.0)  # noqa: E731
    cm = costmap(band)
    config = Config(horizon=3)
    plan = astar_plan(start_state(speed=0.5), (3.0, 0.0), linear_models(), cm, config)
    assert plan.status == "horizon"
    assert plan.depth == 3
    assert np.all(clearance_of(cm, plan.footholds_W) >= config.min_foot_clearance_m)
    assert_allclose(plan.commands[:, 0], 1.0)


def test_exhausted_search_returns_the_deepest_safe_sequence():
    # One action (0.1 m/s: the robot can neither stop nor step in place) and unsafe cells
    # from x = 1 on: the only sequence ends where a swing foot would enter them, so the
    # search exhausts and returns all of it. The answer by hand: each footstep moves its
    # swing pair 2 * STEP_S * 0.1 m; count the footsteps until a pair is unsafe.
    cm = costmap(lambda x, y: corridor(x, y) | (x >= 1.0))
    config = Config(horizon=100, forward_speed_min_mps=0.1, forward_speed_max_mps=0.1)
    start = start_state(speed=0.1)
    plan = astar_plan(start, (3.0, 0.0), linear_models(), cm, config)
    feet, depth = start.feet_W.copy(), 0
    while True:
        pair = DIAGONAL_FEET[(start.next_swing_diagonal + depth) % 2]
        feet[pair, 0] += 2 * STEP_S * 0.1
        if np.any(clearance_of(cm, feet[pair]) < config.min_foot_clearance_m):
            break
        depth += 1
    assert plan.status == "exhausted"
    assert depth > 5 and plan.depth == depth
    assert np.all(clearance_of(cm, plan.footholds_W) >= config.min_foot_clearance_m)


def test_duplicates_are_expanded_once():
    # Uniform cost (no heuristic): the search expands every key of depth 0..3 before it
    # pops a depth-4 node, so its expansions are exactly the distinct (CoM cell, command)
    # keys; without duplicate detection they would be 1 + 10 + 100 + 1000 = 1111.
    # Speeds 0.1..1.0 (the original implementation's set): no stepping in place.
    config = Config(horizon=4, goal_weight_per_m=0.0, forward_speed_min_mps=0.1)
    x0 = 0.005   # CoM positions at the centre of 1 cm cells: no rounding at cell borders
    plan = astar_plan(start_state(x=x0, speed=0.1), (30.0, 0.0), linear_models(),
                      costmap(lambda x, y: np.zeros_like(x, bool), x_range=(-1.005, 4.005), y_range=(-1, 1)),
                      config)
    speeds = np.round(0.1 + np.arange(10) * 0.1, 9)
    keys = {(0, 0)}   # the start: (cell, index of its command 0.1)
    for depth in (1, 2, 3):
        for sequence in itertools.product(range(10), repeat=depth):
            x = x0 + STEP_S * speeds[list(sequence)].sum()
            keys.add((math.floor(round(x / 0.01, 6)), sequence[-1]))
    assert plan.status == "horizon" and plan.depth == 4
    assert plan.expansions == len(keys)
    assert plan.expansions < 1111 / 4


def test_stepping_in_place_counts_as_reaching_the_horizon():
    # Nothing ahead is safe, but standing (0 at rest: nothing moves) is: a stop.
    wall = lambda x, y: corridor(x, y) | (x >= 0.30)  # noqa: E731
    plan = astar_plan(start_state(speed=0.0), (3.0, 0.0), linear_models(),
                      costmap(wall), Config(horizon=5))
    assert plan.status == "horizon"
    assert_allclose(plan.commands, [[0.0, 0.0, 0.0]])


def test_at_the_goal_the_plan_is_a_stop():
    plan = astar_plan(start_state(x=2.98), (3.0, 0.0), linear_models(),
                      costmap(corridor), Config())
    assert plan.status == "goal"
    assert_allclose(plan.first_command, np.zeros(3))


def test_goal_lateral_tolerance_accepts_a_drifted_arrival():
    # 0.1 m to the side of the goal, on its line across: outside the 0.05 m disc.
    state = start_state(x=2.99, y=0.1)
    models = linear_models()
    wide = costmap(lambda x, y: np.abs(y) > 1.0, y_range=(-1.2, 1.2))

    def at_goal_now(**fields):   # the start counts as at the goal: empty plan, a stop
        plan = astar_plan(state, (3.0, 0.0), models, wide, Config(horizon=3, **fields))
        return plan.status == "goal" and plan.depth == 0

    assert not at_goal_now(goal_lateral_tolerance_m=0.0)
    assert at_goal_now(goal_lateral_tolerance_m=0.3)
    assert not at_goal_now(goal_lateral_tolerance_m=0.05)
    # Automatic: forward-only actions cannot correct the offset; with lateral ones, the disc
    # (and the plan steps sideways into it).
    assert at_goal_now()
    assert not at_goal_now(lateral_speeds_mps=[-0.1, 0.1])
    sideways = astar_plan(state, (3.0, 0.0), models, wide,
                          Config(horizon=3, lateral_speeds_mps=[-0.1, 0.1]))
    assert sideways.status == "goal" and np.all(sideways.commands[:, 1] < 0)


def test_reaching_the_goal_ends_the_search():
    plan = astar_plan(start_state(x=2.0), (3.0, 0.0), linear_models(),
                      costmap(corridor), Config(horizon=7))
    assert plan.status == "goal"
    assert np.hypot(*(plan.com_poses_W[-1, :2] - [3.0, 0.0])) <= 0.05
    assert plan.depth < 7


def test_from_rest_rule_of_the_original_implementation():
    config = Config(horizon=3, limit_start_from_rest=True)
    plan = astar_plan(start_state(speed=0.0), (3.0, 0.0), linear_models(),
                      costmap(corridor), config)
    assert_allclose(plan.commands[:, 0], [0.1, 1.0, 1.0])
    free = astar_plan(start_state(speed=0.0), (3.0, 0.0), linear_models(),
                      costmap(corridor), dc.replace(config, limit_start_from_rest=False))
    assert_allclose(free.commands[:, 0], [1.0, 1.0, 1.0])


def test_height_change_limit_keeps_feet_off_a_tall_block():
    # A 0.2 m block from x = 0.7 on, its edge unsafe: its top is safe but too high a step.
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.68) & (x <= 0.72)))
    cm.height_m[cm.geometry.cell_centers()[..., 0] > 0.72] = 0.2
    models = linear_models()
    limited = astar_plan(start_state(speed=0.5), (3.0, 0.0), models, cm,
                         Config(horizon=5, foothold_rules=FootholdRulesConfig(
                             max_foot_height_change_m=0.15)))
    assert np.all(limited.footholds_W[..., 0] < 0.68)
    free = astar_plan(start_state(speed=0.5), (3.0, 0.0), models, cm, Config(horizon=5))
    assert np.any(free.footholds_W[..., 0] > 0.72)


def test_time_budget_returns_the_deepest_node_after_one_expansion():
    plan = astar_plan(start_state(), (3.0, 0.0), linear_models(), costmap(corridor),
                      PlannerConfig(horizon=5, time_budget_s=0.0))
    assert plan.status == "time_budget"
    assert plan.expansions == 1 and plan.depth == 1
    assert_allclose(plan.first_command, [1.0, 0.0, 0.0])


def test_expansion_budget_stops_the_search_at_that_count_whatever_the_time():
    # A budget of expansions ends the search like the time budget, after exactly that many,
    # however much time is left; the escape search has its own; 0 is none.
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90)))
    free = astar_plan(start_state(speed=0.6), (3.0, 0.0), linear_models(), cm,
                      Config(horizon=5))
    assert free.expansions > 3
    capped = astar_plan(start_state(speed=0.6), (3.0, 0.0), linear_models(), cm,
                        Config(horizon=5, expansion_budget=3, time_budget_s=60.0))
    assert capped.status == "time_budget" and capped.expansions == 3
    assert astar_plan(start_state(speed=0.6), (3.0, 0.0), linear_models(), cm,
                      Config(horizon=5, expansion_budget=0)).expansions == free.expansions
    planner = AStarPlanner(linear_models(), Config(horizon=5, escape_expansion_budget=7))
    escape = planner.plan(start_state(speed=0.6), (3.0, 0.0), cm, escape=True)
    assert escape.status == "time_budget" and escape.expansions == 7
    assert planner.plan(start_state(speed=0.6), (3.0, 0.0), cm).expansions == free.expansions


def test_the_consistency_cost_keeps_a_replan_to_the_previous_plan():
    # On an open corridor at 1 m/s the search runs at 1 m/s. Told that the plan being
    # executed goes on at 0.5 m/s, a consistency cost larger than what the slower steps
    # lose keeps it; without the cost (or without a previous plan) the search ignores it.
    cm = costmap(corridor)
    previous = np.tile([0.5, 0.0, 0.0], (5, 1))
    free = AStarPlanner(linear_models(), Config(horizon=5)).plan(start_state(), (3.0, 0.0), cm)
    assert_allclose(free.commands[:, 0], 1.0)
    kept = AStarPlanner(linear_models(), Config(horizon=5, plan_consistency_cost=100.0))
    plan = kept.plan(start_state(), (3.0, 0.0), cm, previous=previous)
    assert_allclose(plan.commands, previous)
    # The consistency cost steers the search; it is not a footstep's cost.
    slow = AStarPlanner(linear_models(), Config(horizon=5, forward_speed_min_mps=0.5,
                                               forward_speed_max_mps=0.5))
    assert_allclose(plan.step_costs, slow.plan(start_state(), (3.0, 0.0), cm).step_costs)
    assert_allclose(kept.plan(start_state(), (3.0, 0.0), cm).commands, free.commands)
    ignored = AStarPlanner(linear_models(), Config(horizon=5)).plan(start_state(), (3.0, 0.0), cm,
                                                                   previous=previous)
    assert_allclose(ignored.commands, free.commands)
    # A previous plan shorter than the horizon binds only the footsteps it covers.
    short = kept.plan(start_state(), (3.0, 0.0), cm, previous=previous[:2])
    assert_allclose(short.commands[:2, 0], 0.5)
    assert_allclose(short.commands[2:, 0], 1.0)
    # The escape search has its own cost, escape_consistency_cost, and only it.
    escaping = AStarPlanner(linear_models(), Config(horizon=5, escape_horizon=5,
                                                    escape_consistency_cost=100.0))
    assert_allclose(escaping.plan(start_state(), (3.0, 0.0), cm, escape=True,
                                  previous=previous).commands, previous)
    assert_allclose(escaping.plan(start_state(), (3.0, 0.0), cm, previous=previous).commands,
                    free.commands)
    assert_allclose(kept.plan(start_state(), (3.0, 0.0), cm, escape=True,
                              previous=previous).commands[:, 0], 1.0)


def test_the_default_budgets_are_counts_so_a_plan_does_not_depend_on_the_machine():
    # The defaults stop the search by expansions; their clocks are only guards. A 40 cm
    # corridor that ends in a wall: the escape search explores about 3,300 nodes, and the
    # defaults give the plan of a search with no clock at all.
    defaults = PlannerConfig()
    assert defaults.expansion_budget > 0 and defaults.escape_expansion_budget > 0
    cm = costmap(lambda x, y: (np.abs(y) > 0.3) | ((x > 0.4) & (x < 2.0)))
    unclocked = dc.replace(defaults, time_budget_s=60.0, escape_time_budget_s=60.0)
    plans = [AStarPlanner(linear_models(), config).plan(start_state(speed=0.0), (3.0, 0.0), cm,
                                                        escape=True)
             for config in (defaults, unclocked)]
    assert plans[0].expansions == plans[1].expansions > 1000
    assert_allclose(plans[0].commands, plans[1].commands)
    capped = AStarPlanner(linear_models(), dc.replace(unclocked, escape_expansion_budget=1000))
    assert capped.plan(start_state(speed=0.0), (3.0, 0.0), cm, escape=True).expansions == 1000


@pytest.mark.parametrize("kind", ["linear", "quadratic", "per_diagonal", "hinged"])
def test_plan_follows_the_models_predictions(kind):
    # Replays the plan footstep by footstep with MotionModelSet.predict_actions and
    # equations (3)-(5): the search's CoM poses, footholds and velocities must be these.
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90)))
    models = {"linear": linear_models(momentum=0.3), "quadratic": quadratic_models(),
              "per_diagonal": per_diagonal_models(), "hinged": hinged_models()}[kind]
    plan = astar_plan(start_state(speed=0.6), (3.0, 0.0), models, cm,
                      Config(horizon=5, yaw_rates_radps=[-0.2, 0.2]))
    assert plan.depth == 5
    state = start_state(speed=0.6)
    for k in range(plan.depth):
        z = np.concatenate([state.v_com_B, state.v_com_prev_B, np.zeros(3), state.v_ref,
                            state.feet_rel_B])
        y = models.predict_actions(z, plan.commands[k:k + 1],
                                   swing_diagonal=state.next_swing_diagonal)[0]
        c, s_ = math.cos(state.yaw), math.sin(state.yaw)
        rotate = lambda v: np.array([c * v[0] - s_ * v[1], s_ * v[0] + c * v[1]])  # noqa: E731
        p_com = state.p_com_W + rotate(y[0:2])
        feet = state.feet_W.copy()
        feet[DIAGONAL_FEET[state.next_swing_diagonal]] += rotate(y[3:5])
        assert_allclose(plan.com_poses_W[k], [*p_com, state.yaw + y[2]], atol=1e-12)
        assert_allclose(plan.footholds_W[k], feet[DIAGONAL_FEET[state.next_swing_diagonal]],
                        atol=1e-12)
        assert_allclose(plan.com_velocities_B[k], y[5:8], atol=1e-12)
        state = PlannerState(p_com_W=p_com, yaw=state.yaw + y[2], v_com_B=y[5:8],
                             v_com_prev_B=state.v_com_B, v_ref=plan.commands[k],
                             v_ref_prev=state.v_ref, feet_W=feet,
                             next_swing_diagonal=1 - state.next_swing_diagonal)


def test_widened_action_set_turns_and_steps_sideways_towards_an_offset_goal():
    config = Config(horizon=5, lateral_speeds_mps=[-0.2, 0.2], yaw_rates_radps=[-0.5, 0.5],
                           yaw_resolution_rad=0.02)
    plan = astar_plan(start_state(speed=0.5), (1.0, 0.6), linear_models(),
                      costmap(lambda x, y: np.abs(y) > 1.0, y_range=(-1.2, 1.2)), config)
    assert plan.status in ("horizon", "goal")
    assert np.any(plan.commands[:, 1:] != 0.0)
    forward = astar_plan(start_state(speed=0.5), (1.0, 0.6), linear_models(),
                         costmap(lambda x, y: np.abs(y) > 1.0, y_range=(-1.2, 1.2)),
                         Config(horizon=5))
    assert np.all(forward.commands[:, 1:] == 0.0)
    # Forward only, the CoM stays on y = 0: at least 0.6 m from the goal.
    assert math.hypot(*(plan.com_poses_W[-1, :2] - [1.0, 0.6])) < 0.6 - 0.1


def test_action_sets():
    paper = make_action_set(np.round(np.arange(11) * 0.1, 9))
    assert len(paper) == 11
    assert_allclose(paper.commands[:, 0], np.arange(11) * 0.1)
    assert_allclose(paper.from_rest, np.arange(11) <= 1)
    wide = make_action_set([0.0, 0.5, 1.0], [-0.1, 0.1], [0.3])
    assert len(wide) == 3 * 3 * 2
    assert {tuple(c) for c in wide.commands} >= {(0.5, -0.1, 0.3), (1.0, 0.0, 0.0)}
    # Lateral speeds near rest only: with |vx| <= 0.3 (here 0.0 and -0.2), not 0.5 or 1.0.
    near_rest = make_action_set([-0.2, 0.0, 0.5, 1.0], [-0.1, 0.1], [0.3],
                                lateral_max_forward_mps=0.3)
    lateral = near_rest.commands[near_rest.commands[:, 1] != 0.0]
    assert sorted(set(lateral[:, 0])) == [-0.2, 0.0]
    assert len(near_rest) == 4 * 2 + 2 * 2 * 2


def test_planner_state_from_high_level_state():
    class HLS:
        p_com_W = np.array([1.0, 2.0, 0.4])
        yaw = math.pi / 2
        v_com_B = np.array([0.3, 0, 0])
        v_com_prev_B = np.array([0.2, 0, 0])
        v_ref = np.array([0.4, 0, 0])
        v_ref_prev = np.array([0.3, 0, 0])
        feet_rel_B = np.c_[FEET, -0.38 * np.ones(4)]
        last_swing_diagonal = 0
    state = PlannerState.from_high_level_state(HLS())
    assert state.next_swing_diagonal == 1
    assert_allclose(state.feet_W[0], [1.0 - 0.13, 2.0 + 0.25])
    assert_allclose(state.feet_rel_B, FEET.ravel(), atol=1e-12)


def test_planner_state_places_the_feet_with_the_trunks_tilt():
    # The trunk rolled 0.2 rad and pitched -0.1 rad, heading 0.3 rad: the feet, given in the
    # tilted base frame, land in the world where R_WB puts them (not where the yaw alone
    # would: centimetres off for a foot 0.38 m below the trunk).
    from scipy.spatial.transform import Rotation
    R_WB = Rotation.from_euler("ZYX", [0.3, -0.1, 0.2]).as_matrix()

    class HLS:
        p_com_W = np.array([1.0, 2.0, 0.4])
        yaw = 0.3
        v_com_B = v_com_prev_B = v_ref = v_ref_prev = np.zeros(3)
        feet_rel_B = np.c_[FEET, -0.38 * np.ones(4)]
        last_swing_diagonal = 1
    HLS.R_WB = R_WB
    state = PlannerState.from_high_level_state(HLS())
    expected = HLS.p_com_W[:2] + (R_WB @ HLS.feet_rel_B.T).T[:, :2]
    assert_allclose(state.feet_W, expected, atol=1e-12)
    yaw_only = HLS.p_com_W[:2] + FEET @ np.array([[math.cos(0.3), -math.sin(0.3)],
                                                  [math.sin(0.3), math.cos(0.3)]]).T
    assert np.abs(state.feet_W - yaw_only).max() > 0.05


def test_the_models_read_the_feet_in_the_tilted_base_frame_as_the_data_recorded_them():
    # A rolled trunk (0.05 rad): the feet's y in the base frame differ from their planar
    # offsets by 0.38 m * sin(0.05). A model whose swing feet move -10 x the feet's summed y
    # (as the surrogate's FDM roughly does) must be given the base-frame y, the footstep
    # data's definition: the plan's first footholds follow from them, not from the planar.
    from scipy.spatial.transform import Rotation
    R_WB = Rotation.from_euler("ZYX", [0.0, 0.0, 0.05]).as_matrix()

    class HLS:
        p_com_W = np.array([0.0, 0.0, 0.4])
        yaw = 0.0
        v_com_B = v_com_prev_B = v_ref = v_ref_prev = np.array([0.5, 0.0, 0.0])
        feet_rel_B = np.c_[FEET, -0.38 * np.ones(4)]
        last_swing_diagonal = 1
    HLS.R_WB = R_WB
    start = PlannerState.from_high_level_state(HLS())
    assert_allclose(start.feet_rel_B, FEET.ravel(), atol=1e-12)       # as measured
    linear = linear_models(momentum=0.3)
    specs = {}
    for name, model in linear.models.items():
        coef = np.array(model.coef)
        if name == "fdm":
            coef[1, [13, 15, 17, 19]] = -10.0 / 4       # dy per m of each foot's y
        specs[name] = {"kind": "linear", "inputs": model.inputs, "coef": coef.tolist(),
                       "intercept": model.intercept.tolist()}
    models = MotionModelSet(specs)
    plan = astar_plan(start, (3.0, 0.0), models, costmap(corridor), Config(horizon=1))
    z = np.concatenate([HLS.v_com_B, HLS.v_com_prev_B, np.zeros(3), HLS.v_ref, FEET.ravel()])
    y = models.predict_actions(z, plan.commands[:1], swing_diagonal=0)[0]
    expected = start.feet_W[list(DIAGONAL_FEET[0])] + y[3:5]
    assert_allclose(plan.footholds_W[0], expected, atol=1e-12)
    planar = ((start.feet_W - start.p_com_W)).ravel()
    assert np.abs(planar - FEET.ravel()).max() > 0.015      # the case tells them apart


@pytest.mark.parametrize("outside", [(-2.0, 0.0), (10.0, 0.0), (0.5, 5.0), (0.5, -5.0)])
def test_footholds_outside_the_map_are_unsafe(outside):
    # A tiny map around the start only, with nothing unsafe on it: every step that leaves it
    # is rejected, though the border cells next to the outside are usable.
    free = lambda x, y: np.zeros_like(x, bool)  # noqa: E731
    tiny = costmap(free, x_range=(-0.5, 0.5), y_range=(-0.3, 0.3))
    tiny.distance_m[:] = np.inf
    plan = astar_plan(start_state(speed=0.5), outside, linear_models(), tiny,
                      Config(horizon=3))
    assert plan.depth > 0
    assert np.all(clearance_of(tiny, plan.footholds_W) >= 0.025)
    assert np.all(np.abs(plan.footholds_W[..., 0]) <= 0.5)
    assert np.all(np.abs(plan.footholds_W[..., 1]) <= 0.3)


def test_heading_term_turns_a_misaligned_robot_towards_the_goal():
    # Heading 0.1 rad to the left of a goal 3 m straight ahead, yaw-rate actions available.
    start = start_state(yaw=0.1, speed=0.5)
    cm = costmap(lambda x, y: np.abs(y) > 1.0, y_range=(-1.2, 1.2))
    models = linear_models()
    config = Config(horizon=5, yaw_rates_radps=[-0.2, 0.2], yaw_resolution_rad=0.02,
                    steer_cost=0.5, heading_weight_per_rad=100.0)
    plan = astar_plan(start, (3.0, 0.0), models, cm, config)
    assert plan.commands[0, 2] < 0.0          # turns right, towards the goal
    final_yaw = plan.com_poses_W[-1, 2]
    bearing = math.atan2(-plan.com_poses_W[-1, 1], 3.0 - plan.com_poses_W[-1, 0])
    assert abs(final_yaw - bearing) < 0.1 - 0.05
    # Without the heading term, Euclidean progress alone does not turn it (the offset costs
    # almost nothing 3 m away) once steering has a price.
    greedy = astar_plan(start, (3.0, 0.0), models, cm,
                        dc.replace(config, heading_weight_per_rad=0.0))
    assert np.all(greedy.commands[:, 2] == 0.0)


def test_steer_cost_is_paid_per_steering_footstep():
    start = start_state(speed=0.5)
    cm = costmap(lambda x, y: np.abs(y) > 1.0, y_range=(-1.2, 1.2))
    config = Config(horizon=3, lateral_speeds_mps=[-0.1, 0.1], steer_cost=0.5,
                    lateral_max_forward_speed_mps=2.0)
    # An aligned robot on a straight corridor has nothing to gain by steering.
    plan = astar_plan(start, (3.0, 0.0), linear_models(), cm, config)
    assert np.all(plan.commands[:, 1:] == 0.0)
    assert_allclose(plan.step_costs, 1.0)
    # A goal to the side makes it steer, and each steering footstep costs 1 + 0.5.
    side = astar_plan(start, (1.0, 0.5), linear_models(), cm, config)
    steering = np.any(side.commands[:, 1:] != 0.0, axis=1)
    assert steering.any()
    assert_allclose(side.step_costs[steering], 1.5)


def quadratic_models() -> MotionModelSet:
    """The linear test models (momentum 0.3) plus known second-order terms, as a "poly2"
    model set: CoM dx gains 0.2 * v_ref_vx * v_com_vy, foot dy gains 0.1 * v_ref_vx^2."""
    linear = linear_models(momentum=0.3)
    specs = {}
    for name, model in linear.models.items():
        extra = np.zeros((model.coef.shape[0], 2))
        if name == "cdm":
            extra[0, 0] = 0.2
        if name == "fdm":
            extra[1, 1] = 0.1
        specs[name] = {"kind": "poly2", "inputs": model.inputs, "terms": [[6, 1], [6, 6]],
                       "coef": np.hstack([model.coef, extra]).tolist(),
                       "intercept": model.intercept.tolist()}
    return MotionModelSet(specs)


def hinged_models() -> MotionModelSet:
    """The linear test models (momentum 0.3) whose response to the forward speed change dv =
    v_ref vx - v_com vx saturates, as a "hinged" set (knots 0.2, 0.5 m/s): beyond 0.5 m/s of
    change the CoM's dx and the next vx gain nothing more (-STEP_S, -0.7 per m/s past the knot),
    braking harder than 0.2 m/s moves the feet 0.1 m per m/s past it further forward, and
    speeding up by more than 0.2 m/s moves them 0.05 m per m/s past it less far."""
    linear = linear_models(momentum=0.3)
    specs = {}
    for name, model in linear.models.items():
        hinges = np.zeros((model.coef.shape[0], 4))      # up 0.2, up 0.5, down 0.2, down 0.5
        if name == "cdm":
            hinges[0, 1] = -STEP_S * 0.7
        if name == "fdm":
            hinges[0, 0], hinges[0, 2] = -0.05, 0.1
        if name == "cvm":
            hinges[0, 1] = -0.7
        specs[name] = {"kind": "linear", "inputs": model.inputs, "speed_change_knots": [0.2, 0.5],
                       "coef": np.hstack([model.coef, hinges]).tolist(),
                       "intercept": model.intercept.tolist()}
    return MotionModelSet(specs, "hinged")


def per_diagonal_models() -> MotionModelSet:
    """The linear test models (momentum 0.3), but when FR+RL swing the CoM and the feet also
    drift 2 cm to the left (+y) per footstep: a model set with one model per diagonal."""
    form = linear_models(momentum=0.3).polynomial
    bias = np.array(form.bias)
    bias[1, 1] += 0.02   # CDM dy
    bias[1, 4] += 0.02   # FDM dy
    return MotionModelSet.from_linear_form(bias, form.weights)


def test_polynomial_form_is_exact_for_linear_quadratic_and_per_diagonal_models():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (50, 20))
    D = rng.integers(0, 2, 50)
    for models in (linear_models(momentum=0.3), quadratic_models(), per_diagonal_models()):
        form = models.polynomial
        expected = form.bias[D] + np.einsum("ni,nio->no", X, form.weights[D])
        if form.quad.shape[1]:
            expected += np.einsum("ni,noij,nj->no", X, form.quad[D], X)
        assert_allclose(models.predict_inputs(X, swing_diagonal=D), expected, atol=1e-12)
    quad = quadratic_models().polynomial.quad
    assert quad[0, 0, 6, 1] == pytest.approx(0.1) and quad[0, 0, 1, 6] == pytest.approx(0.1)
    assert quad[0, 4, 6, 6] == pytest.approx(0.1)          # foot dy: output 4
    assert np.count_nonzero(quad) == 2 * 3                # the same for both diagonals
    assert linear_models().polynomial.quad.shape == (2, 0, 20, 20)   # linear: no quadratic part
    assert linear_models().polynomial.hinge.shape == (2, 0, 8)         # and no hinges
    split = per_diagonal_models()
    assert split.per_diagonal and not linear_models().per_diagonal
    both = split.predict_inputs(X[:2], swing_diagonal=[0, 1])
    assert_allclose(both[1] - both[0], split.predict_inputs(X[1:2], swing_diagonal=1)[0]
                    - split.predict_inputs(X[0:1], swing_diagonal=0)[0])
    assert_allclose(split.predict_inputs(X[:1], swing_diagonal=1)[0, [1, 4]]
                    - split.predict_inputs(X[:1], swing_diagonal=0)[0, [1, 4]], [0.02, 0.02])
    with pytest.raises(UsageError, match="swing diagonal"):
        split.predict_inputs(X)


def step_up_costmap(edge_x=0.70, height=0.06):
    """A corridor with a step up at edge_x (its edge unsafe for 2 cm either side)."""
    cm = costmap(lambda x, y: corridor(x, y) | (np.abs(x - edge_x) <= 0.02))
    cm.height_m[cm.geometry.cell_centers()[..., 0] > edge_x] = height
    return cm


def swing_moves(plan, start):
    """(footstep, foot, lift-off xy, foothold xy) of every planned swing, in order."""
    feet = start.feet_W.copy()
    for k, (footholds, diagonal) in enumerate(zip(plan.footholds_W, plan.swing_diagonals)):
        for foot, xy in zip(DIAGONAL_FEET[diagonal], footholds):
            yield k, foot, feet[foot].copy(), xy
            feet[foot] = xy


def footholds_stepping_up(plan, start, edge_x=0.70):
    """x of each planned swing foothold that lands past edge_x from a lift-off before it."""
    return np.array([xy[0] for _, _, before, xy in swing_moves(plan, start)
                     if before[0] < edge_x < xy[0]])


def test_step_up_margin_keeps_a_foot_that_steps_up_clear_of_the_edge_behind_it():
    models = linear_models()
    start = start_state(x=-0.1, speed=0.5)   # unchecked, two feet land at 0.75
    margin, clearance = 0.07, 0.025
    config = Config(horizon=7, min_foot_clearance_m=clearance,
                    foothold_rules=FootholdRulesConfig(step_up_margin_feet="any"))
    for edge_height, checked_expected in ((0.06, True), (-0.06, False)):
        cm = step_up_costmap(height=edge_height)
        checked = astar_plan(start, (1.6, 0.0), models, cm,
                             with_rules(config, step_up_margin_m=margin))
        unchecked = astar_plan(start, (1.6, 0.0), models, cm, config)
        up_checked = footholds_stepping_up(checked, start)
        up_unchecked = footholds_stepping_up(unchecked, start)
        assert len(up_checked) and len(up_unchecked)
        assert up_unchecked.min() < 0.72 + margin + clearance - 0.01
        if checked_expected:
            # The unsafe band ends at 0.72: a foot that steps up lands at least
            # margin + clearance past it (less a cell of rounding).
            assert up_checked.min() >= 0.72 + margin + clearance - 0.01
        else:
            # Stepping down the check does not apply: the same plan.
            assert_allclose(checked.footholds_W, unchecked.footholds_W)
        for plan in (checked, unchecked):
            assert np.all(clearance_of(cm, plan.footholds_W) >= clearance)


def staggered_step_costmap(edge_x=0.70, height=0.06):
    """A step up whose edge is at edge_x on the left (y > 0) and a front-to-rear foot
    spacing earlier on the right: FL and RR (one swing diagonal) cross it together. Its
    edges, and the seam along y = 0 between them, are unsafe for 2 cm either side."""
    rear_edge = edge_x - (FEET[0, 0] - FEET[3, 0])

    def edge(x, y):
        return np.where(y > 0, edge_x, rear_edge)

    def unsafe(x, y):
        seam = (np.abs(y) <= 0.02) & (x >= rear_edge - 0.02) & (x <= edge_x + 0.02)
        return corridor(x, y) | (np.abs(x - edge(x, y)) <= 0.02) | seam
    cm = costmap(unsafe)
    centres = cm.geometry.cell_centers()
    cm.height_m[centres[..., 0] > edge(centres[..., 0], centres[..., 1])] = height
    return cm, edge


def pair_step_ups(plan, start, edge):
    """(footstep, foot, x) of every planned swing foothold that steps up, and the set of
    footsteps whose two swing feet both step up."""
    ups = []
    for k, foot, before, xy in swing_moves(plan, start):
        e = float(edge(xy[0], xy[1]))
        if before[0] < e < xy[0]:
            ups.append((k, foot, xy[0] - e))
    steps = [k for k, _, _ in ups]
    return ups, {k for k in steps if steps.count(k) == 2}


def test_step_up_margin_both_checks_only_footsteps_whose_two_swing_feet_step_up():
    models = linear_models()
    start = start_state(x=-0.1, speed=0.5)
    margin, clearance = 0.07, 0.025
    config = Config(horizon=7, min_foot_clearance_m=clearance)
    # One edge across the walkway: front and rear feet never step up together, so "both"
    # plans as with no margin, and "any" does not.
    cm = step_up_costmap()
    unchecked = astar_plan(start, (1.6, 0.0), models, cm, config)
    both = astar_plan(start, (1.6, 0.0), models, cm,
                      with_rules(config, step_up_margin_m=margin, step_up_margin_feet="both"))
    any_ = astar_plan(start, (1.6, 0.0), models, cm,
                      with_rules(config, step_up_margin_m=margin, step_up_margin_feet="any"))
    assert_allclose(both.footholds_W, unchecked.footholds_W)
    assert any_.footholds_W.shape != unchecked.footholds_W.shape or not np.allclose(
        any_.footholds_W, unchecked.footholds_W)
    # A staggered edge that a diagonal crosses with both feet at once: "both" keeps those
    # feet margin + clearance past the band (less a cell), where the unchecked plan does not.
    cm, edge = staggered_step_costmap()
    unchecked = astar_plan(start, (1.6, 0.0), models, cm, config)
    both = astar_plan(start, (1.6, 0.0), models, cm,
                      with_rules(config, step_up_margin_m=margin, step_up_margin_feet="both"))
    needed = 0.02 + margin + clearance - 0.01
    ups, pairs = pair_step_ups(unchecked, start, edge)
    assert pairs and min(d for k, _, d in ups if k in pairs) < needed
    ups, pairs = pair_step_ups(both, start, edge)
    assert pairs and min(d for k, _, d in ups if k in pairs) >= needed
    for plan in (unchecked, both):
        assert np.all(clearance_of(cm, plan.footholds_W) >= clearance)


def level_changing_footsteps(plan, start, edge_x=0.70):
    """Indices of the planned footsteps in which a swing foot crosses edge_x."""
    return sorted({k for k, _, before, xy in swing_moves(plan, start)
                   if (before[0] < edge_x) != (xy[0] < edge_x)})


def test_level_changes_limit_the_speed_change():
    models = linear_models()   # the CoM velocity after a step is its command
    start = start_state(x=-0.1, speed=0.2)
    limit = 0.3
    config = Config(horizon=7, min_foot_clearance_m=0.025)
    for height in (0.06, -0.06):          # a step up, and a step down
        cm = step_up_costmap(height=height)
        plans = {k: astar_plan(start, (1.6, 0.0), models, cm,
                               with_rules(config, level_change_max_speed_change_mps=k))
                 for k in (math.inf, limit)}
        changes = {}
        for k, plan in plans.items():
            speeds = np.concatenate([[0.2], plan.commands[:, 0]])
            steps = level_changing_footsteps(plan, start)
            assert steps
            changes[k] = np.abs(speeds[1:] - speeds[:-1])[steps]
            assert np.all(clearance_of(cm, plan.footholds_W) >= 0.025)
        # Unlimited, the greedy search speeds up across the edge; limited, it may not.
        assert changes[math.inf].max() > limit + 1e-9
        assert changes[limit].max() <= limit + 1e-9


def test_clearance_grows_with_the_speed_change():
    gap = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.95)))
    models = linear_models()   # the CoM velocity after a step is its command
    per_mps = 0.1
    plans = {k: astar_plan(start_state(speed=1.0), (3.0, 0.0), models, gap,
                           Config(horizon=5, min_foot_clearance_m=0.025, foothold_rules=(
                               FootholdRulesConfig(clearance_per_speed_change_s=k))))
             for k in (0.0, per_mps)}

    def deficits(plan):
        """Per step: clearance minus what the speed-dependent rule asks (< 0: too close)."""
        v_before = np.concatenate([[1.0], plan.commands[:-1, 0]])
        needed = 0.025 + per_mps * np.abs(plan.commands[:, 0] - v_before)
        return clearance_of(gap, plan.footholds_W).reshape(-1, 2).min(axis=1) - needed

    assert plans[per_mps].depth == 5 and np.all(deficits(plans[per_mps]) >= -1e-9)
    assert np.any(deficits(plans[0.0]) < 0)     # the fixed clearance plan would break it


def test_backward_commands_return_to_an_overshot_goal_but_only_from_near_rest():
    models = linear_models()
    cm = costmap(corridor)
    backward = Config(forward_speed_min_mps=-0.2, reverse_max_speed_mps=0.3)
    past_goal = dict(x=3.15)
    # At rest 0.15 m past the goal: the forward-only set can only stand still ...
    stuck = astar_plan(start_state(speed=0.0, **past_goal), (3.0, 0.0), models, cm, Config())
    assert stuck.first_command[0] == 0.0
    # ... with backward speeds the robot walks back, and the plan reaches the goal.
    back = astar_plan(start_state(speed=0.0, **past_goal), (3.0, 0.0), models, cm, backward)
    assert back.first_command[0] < 0.0
    assert back.status == "goal"
    # Trotting forward at 1 m/s, no backward command is a successor (the models never saw
    # one), at any depth of the plan.
    fast = astar_plan(start_state(speed=1.0, **past_goal), (3.0, 0.0), models, cm, backward)
    assert fast.first_command[0] >= 0.0
    speeds = np.concatenate([[1.0], fast.com_velocities_B[:-1, 0]])
    assert np.all((fast.commands[:, 0] >= 0.0) | (np.abs(speeds) <= 0.3 + 1e-9))
    assert np.any(fast.commands[:, 0] < 0.0)   # once it has slowed down, it backs up


def test_error_margin_follows_the_error_model():
    # A foothold error model that grows with the speed change only (sigma = 0.06 s *
    # |command vx - CoM vx|), k = 1: every planned foothold keeps the clearance plus that
    # margin, computed by hand from the plan's commands and predicted velocities; without
    # the margin the same search lands a foot inside it.
    from quadstep.motion_models.foothold_error import FootholdErrorModel
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90)))
    models = linear_models(momentum=0.5)
    models.foothold_error = FootholdErrorModel([0.0, 0.06, 0.0, 0.0, 0.0, 0.0])
    config = Config(horizon=5)

    def margins(plan):
        v_com = np.concatenate([[1.0], plan.com_velocities_B[:-1, 0]])
        needed = config.min_foot_clearance_m + 0.06 * np.abs(plan.commands[:, 0] - v_com)
        return clearance_of(cm, plan.footholds_W).reshape(-1, 2) - needed[:, None]

    with_margin = astar_plan(start_state(), (3.0, 0.0), models, cm,
                             with_rules(config, error_margin_sigmas=1.0))
    without = astar_plan(start_state(), (3.0, 0.0), models, cm, config)
    assert with_margin.depth == 5 and without.depth == 5
    assert np.all(margins(with_margin) >= -1e-9)
    assert np.any(margins(without) < 0)


def test_error_margin_needs_an_error_model():
    with pytest.raises(ValueError, match="foothold error model"):
        astar_plan(start_state(), (3.0, 0.0), linear_models(), costmap(corridor),
                   with_rules(Config(), error_margin_sigmas=1.0))


def test_unsafe_risk_is_the_gaussian_tail_of_the_error_model_and_is_in_the_step_cost():
    # A constant foothold error (mean norm 0.02 m: per-axis spread 0.02 / sqrt(pi / 2)); each
    # planned step's cost is step_cost + weight * sum over its pair of Q(d / spread), d the
    # foothold's distance to the nearest unsafe cell: computed here by hand from the plan.
    from scipy.stats import norm

    from quadstep.motion_models.foothold_error import FootholdErrorModel
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90)))
    models = linear_models()
    models.foothold_error = FootholdErrorModel([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    weight = 40.0
    plan = astar_plan(start_state(), (3.0, 0.0), models, cm,
                      Config(horizon=5, foot_weight_per_m=0.0, unsafe_risk_weight=weight))
    assert plan.depth == 5
    spread = 0.02 / math.sqrt(math.pi / 2.0)
    d = clearance_of(cm, plan.footholds_W).reshape(-1, 2)
    expected = 1.0 + weight * norm.sf(d / spread).sum(axis=1)
    np.testing.assert_allclose(plan.step_costs, expected, rtol=1e-9, atol=1e-12)
    assert np.any(expected > 1.0 + 1e-6)      # some foothold is near enough to the gap to count


def test_unsafe_risk_grows_with_the_acceleration_alone():
    # sigma = 0.02 + 0.05 max(0, command vx - CoM vx): from 0.3 m/s the plan speeds up, and
    # each step's risk is the Gaussian tail at the sigma of its own acceleration (computed
    # by hand from the plan's commands and predicted velocities); slowing down adds nothing.
    from scipy.stats import norm

    from quadstep.motion_models.foothold_error import FootholdErrorModel
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90)))
    models = linear_models(momentum=0.5)
    models.foothold_error = FootholdErrorModel([0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05])
    weight = 40.0
    plan = astar_plan(start_state(speed=0.3), (3.0, 0.0), models, cm,
                      Config(horizon=5, foot_weight_per_m=0.0, unsafe_risk_weight=weight))
    assert plan.depth == 5
    v_com = np.concatenate([[0.3], plan.com_velocities_B[:-1, 0]])
    acceleration = np.maximum(plan.commands[:, 0] - v_com, 0.0)
    assert acceleration.max() > 0.2
    spread = (0.02 + 0.05 * acceleration) / math.sqrt(math.pi / 2.0)
    d = clearance_of(cm, plan.footholds_W).reshape(-1, 2)
    expected = 1.0 + weight * norm.sf(d / spread[:, None]).sum(axis=1)
    np.testing.assert_allclose(plan.step_costs, expected, rtol=1e-9, atol=1e-12)
    # A six-feature model (before the acceleration) is the same model with 0 for it (and for
    # the sway).
    assert_allclose(FootholdErrorModel([0.02, 0.01, 0, 0, 0, 0]).coef,
                    [0.02, 0.01, 0, 0, 0, 0, 0, 0])


def test_unsafe_risk_with_a_laplace_tail_is_its_exponential_tail():
    # The same, with the error model's Laplace tail: per-axis scale b = 0.02 / (1 + asinh(1)
    # / sqrt(2)) (the scale whose 2-D error has mean norm 0.02), a miss beyond d with
    # probability exp(-d / b) / 2; a heavier tail than the Gaussian's at the same mean norm.
    from scipy.stats import laplace, norm

    from quadstep.motion_models.foothold_error import LAPLACE_MEAN_NORM, FootholdErrorModel
    rng = np.random.default_rng(1)
    assert abs(np.hypot(*rng.laplace(size=(2, 400000))).mean() - LAPLACE_MEAN_NORM) < 0.01
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90)))
    models = linear_models()
    models.foothold_error = FootholdErrorModel([0.02, 0.0, 0.0, 0.0, 0.0, 0.0], tail="laplace")
    weight = 40.0
    plan = astar_plan(start_state(), (3.0, 0.0), models, cm,
                      Config(horizon=5, foot_weight_per_m=0.0, unsafe_risk_weight=weight))
    assert plan.depth == 5
    b = 0.02 / LAPLACE_MEAN_NORM
    d = clearance_of(cm, plan.footholds_W).reshape(-1, 2)
    expected = 1.0 + weight * laplace.sf(d, scale=b).sum(axis=1)
    np.testing.assert_allclose(plan.step_costs, expected, rtol=1e-9, atol=1e-12)
    assert np.any(expected > 1.0 + 1e-6)
    far = 0.08    # beyond 4 spreads the Laplace tail is far above the Gaussian's
    assert laplace.sf(far, scale=b) > 20 * norm.sf(far / (0.02 / math.sqrt(math.pi / 2.0)))
    with pytest.raises(UsageError, match="tail"):
        FootholdErrorModel([0.02, 0.0, 0.0, 0.0, 0.0, 0.0], tail="cauchy")


def test_unsafe_risk_with_a_mixture_tail_adds_the_lurch_where_the_pair_steps_down_unevenly():
    # The mixture: a 2 cm core, and a lurch of spread 0.05 m whose probability is 2 % on
    # level ground and logistic(-3.9 + 100 x 0.05) = 75 % where one foot of the pair steps
    # 5 cm down and the other does not. On a corridor with a gap and a 5 cm step down, each
    # step's cost is step_cost + weight * sum over its pair of (1 - P) Q(d / s) + P Q(d / 0.05),
    # by hand from the plan's footholds and their level changes.
    from scipy.stats import norm

    from quadstep.motion_models.foothold_error import FootholdErrorModel
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90))
                 | (np.abs(x - 0.55) < 0.015), height_fn=lambda x, y: np.where(x > 0.55, -0.05, 0.0))
    models = linear_models()
    coef = (-3.9, 100.0, 0.0, 0.0, 0.0)
    models.foothold_error = FootholdErrorModel([0.02, 0.0, 0.0, 0.0, 0.0, 0.0], tail="mixture",
                                               lurch_coef=coef, lurch_spread_m=0.05)
    weight = 40.0
    start = start_state()
    plan = astar_plan(start, (3.0, 0.0), models, cm,
                      Config(horizon=5, foot_weight_per_m=0.0, unsafe_risk_weight=weight))
    assert plan.depth == 5
    heights = np.where(plan.footholds_W[..., 0] > 0.55, -0.05, 0.0)           # (5, 2)
    feet_h = np.where(start.feet_W[:, 0] > 0.55, -0.05, 0.0)                   # (4,)
    previous = np.empty_like(heights)
    for k, swing in enumerate(plan.swing_diagonals):
        pair = list(DIAGONAL_FEET[swing])
        previous[k] = feet_h[pair]
        feet_h[pair] = heights[k]
    down = np.maximum(previous - heights, 0.0)
    uneven = np.abs(down - down[:, ::-1])
    lurch = 1.0 / (1.0 + np.exp(-(coef[0] + coef[1] * uneven)))
    spread = 0.02 / math.sqrt(math.pi / 2.0)
    d = clearance_of(cm, plan.footholds_W).reshape(-1, 2)
    miss = (1.0 - lurch) * norm.sf(d / spread) + lurch * norm.sf(d / 0.05)
    np.testing.assert_allclose(plan.step_costs, 1.0 + weight * miss.sum(axis=1), rtol=1e-9,
                               atol=1e-12)
    assert np.any(uneven > 0.04)          # the plan crosses the step down one foot at a time


def test_foothold_error_model_tail_round_trips_and_is_chosen_by_likelihood(tmp_path):
    from quadstep.motion_models.foothold_error import FootholdErrorModel
    model = FootholdErrorModel([0.02, 0.01, 0.0, 0.0, 0.0, 0.0], {"k": 1}, "laplace")
    model.save(tmp_path)
    loaded = FootholdErrorModel.load(tmp_path)
    assert loaded.tail == "laplace" and loaded.meta == {"k": 1}
    assert_allclose(loaded.coef, model.coef)
    # beyond: P(|one axis's error| > d) under each tail, the scale from the features.
    from scipy.stats import laplace, norm

    from quadstep.motion_models.foothold_error import GAUSSIAN_MEAN_NORM, LAPLACE_MEAN_NORM
    row = np.array([[1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])     # sigma = 0.02 + 0.01 * 2
    assert_allclose(model.beyond(row, 0.05), 2 * laplace.sf(0.05, scale=0.04 / LAPLACE_MEAN_NORM))
    assert_allclose(model.beyond(row, 0.05, "gaussian"),
                    2 * norm.sf(0.05, scale=0.04 / GAUSSIAN_MEAN_NORM))
    # Errors drawn from a Laplace law are likelier under the Laplace tail, Gaussian ones
    # under the Gaussian (the same mean norm, 0.02 m).
    rng = np.random.default_rng(2)
    features = np.tile([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], (20000, 1))
    flat = FootholdErrorModel([0.02, 0.0, 0.0, 0.0, 0.0, 0.0])
    for draw, better in ((rng.laplace(0.0, 0.02 / LAPLACE_MEAN_NORM, (20000, 2)), "laplace"),
                         (rng.normal(0.0, 0.02 / GAUSSIAN_MEAN_NORM, (20000, 2)), "gaussian")):
        other = "gaussian" if better == "laplace" else "laplace"
        assert (flat.axis_log_likelihood(features, draw, better)
                > flat.axis_log_likelihood(features, draw, other))


def test_shortfall_distance_is_the_distance_along_a_direction_to_the_first_unsafe_cell():
    # Sphere tracing on the usable distance: from x = 0.2 towards a band unsafe from x = 0.5,
    # 0.3 m (within a cell); away from it, the reach; along y, past nothing, the reach too;
    # from an unsafe cell, 0.
    from quadstep.planning.footholds import SHORTFALL_REACH_M, shortfall_distance
    from quadstep.planning.layout import INV_GRID, N_PARAMS, ORIGIN_X, ORIGIN_Y
    cm = costmap(lambda x, y: (x >= 0.5) & (x <= 0.6))
    p = np.zeros(N_PARAMS)
    p[ORIGIN_X], p[ORIGIN_Y] = cm.geometry.origin_xy
    p[INV_GRID] = 1.0 / cm.geometry.resolution
    usable = cm.usable_distance_m
    assert shortfall_distance(0.2, 0.0, 1.0, 0.0, p, usable) == pytest.approx(0.3, abs=0.01)
    assert shortfall_distance(0.8, 0.0, -1.0, 0.0, p, usable) == pytest.approx(0.2, abs=0.01)
    assert shortfall_distance(0.2, 0.0, -1.0, 0.0, p, usable) == SHORTFALL_REACH_M
    assert shortfall_distance(0.2, 0.0, 0.0, 1.0, p, usable) == SHORTFALL_REACH_M
    assert shortfall_distance(0.55, 0.0, 1.0, 0.0, p, usable) == 0.0
    slant = math.sqrt(0.5)      # at 45 degrees the band is 0.3 / cos(45) away
    assert shortfall_distance(0.3, 0.0, slant, slant, p, usable) == pytest.approx(
        0.2 / slant, abs=0.015)


def test_unsafe_risk_adds_the_shortfall_against_the_speed_change():
    # An error model with the shortfall alone, b = 0.01 + 0.05 acceleration + 0.02
    # deceleration: each planned step costs step_cost + weight * sum over its pair of
    # exp(-d' / b) / 2, d' the distance from the foothold to the gap behind it along the
    # heading when the step speeds up, ahead of it when it slows down (measured here on the
    # costmap at 1 mm, the search's sphere tracing within a cell of it).
    from quadstep.motion_models.foothold_error import FootholdErrorModel
    from quadstep.planning.footholds import SHORTFALL_REACH_M
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.70) & (x <= 0.82)))
    models = linear_models(momentum=0.5)
    models.foothold_error = FootholdErrorModel([0.0] * 6,
                                               shortfall_coef=(0.01, 0.05, 0.02, 0, 0, 0))
    weight = 40.0
    plan = astar_plan(start_state(speed=0.4), (3.0, 0.0), models, cm,
                      Config(horizon=5, foot_weight_per_m=0.0, unsafe_risk_weight=weight))
    assert plan.depth == 5
    v_com = np.concatenate([[0.4], plan.com_velocities_B[:-1, 0]])
    dv = plan.commands[:, 0] - v_com
    b = 0.01 + 0.05 * np.maximum(dv, 0) + 0.02 * np.maximum(-dv, 0)
    reach = np.arange(0.0, SHORTFALL_REACH_M, 0.001)

    def along(xy, direction):
        points = np.column_stack([xy[0] + direction * reach, np.full(len(reach), xy[1])])
        blocked = clearance_of(cm, points) <= 0
        return reach[np.argmax(blocked)] if blocked.any() else SHORTFALL_REACH_M

    d = np.array([[along(xy, -1.0 if dv[k] >= 0 else 1.0) for xy in plan.footholds_W[k]]
                  for k in range(plan.depth)])
    low = 1.0 + weight * (0.5 * np.exp(-(d + 0.01) / b[:, None])).sum(axis=1)
    high = 1.0 + weight * (0.5 * np.exp(-np.maximum(d - 0.01, 0) / b[:, None])).sum(axis=1)
    assert np.all(plan.step_costs >= low - 1e-12) and np.all(plan.step_costs <= high + 1e-12)
    # The shortfall is in the costs (without it every step would cost exactly 1), and the
    # search keeps the feet it speeds up with well clear of the gap behind them.
    assert np.any(low > 1.0 + 1e-3)
    assert not np.any((d < 0.1) & (dv[:, None] > 0.1))


def test_the_shortfall_prices_a_foothold_beyond_a_gap_only_when_speeding_up():
    # One foothold 6 cm past a gap's far edge: the shortfall costs where the step speeds
    # up (the foot lands short, towards the gap) and not where it slows down (it lands long,
    # away from it); the model's own shortfall_beyond gives the same number.
    from quadstep.motion_models.foothold_error import FootholdErrorModel
    from quadstep.planning.astar import _parameters
    from quadstep.planning.footholds import unsafe_risk
    from quadstep.planning.layout import (C_A, C_B, C_HEIGHT, C_USABLE, INV_GRID, N_COLUMNS,
                                          ORIGIN_X, ORIGIN_Y)
    cm = costmap(lambda x, y: (x >= 0.5) & (x <= 0.605))
    model = FootholdErrorModel([0.0] * 6, shortfall_coef=(0.01, 0.05, 0.02, 0.0, 0.5, 0.0))
    p = _parameters(Config(), make_action_set([0.0, 0.5, 1.0]), 0.05, 0.12, None, model)
    p[ORIGIN_X], p[ORIGIN_Y] = cm.geometry.origin_xy
    p[INV_GRID] = 1.0 / cm.geometry.resolution
    t = np.zeros((1, N_COLUMNS))
    t[0, C_A:C_A + 2], t[0, C_B:C_B + 2] = (0.66, 0.0), (2.0, 0.3)   # B far from anything
    t[0, C_USABLE], t[0, C_USABLE + 1] = 0.06, 1.0
    for dv in (0.4, 0.0, -0.4):
        risk = unsafe_risk(t, 0, 0.0, 0.0, dv, 0.0, 0.0, 1.0, 0.0, p, cm.usable_distance_m, 0.0)
        reach = 0.3 if dv < 0 else 0.06      # ahead: the far foot's 0.3 m reach
        expected = model.shortfall_beyond([dv, dv], [reach, 0.3]).sum()
        assert risk == pytest.approx(expected, rel=0.3), dv
    assert unsafe_risk(t, 0, 0.0, 0.0, 0.4, 0.0, 0.0, 1.0, 0.0, p, cm.usable_distance_m, 0.0) > 50 * \
        unsafe_risk(t, 0, 0.0, 0.0, -0.4, 0.0, 0.0, 1.0, 0.0, p, cm.usable_distance_m, 0.0)
    # Where the pair changes level (foot B steps 5 cm up; a gap's 30 cm would count as none)
    # the scale grows by 0.5 x acceleration x 0.05 m.
    t[0, C_HEIGHT + 1] = 0.05
    stepping = unsafe_risk(t, 0, 0.0, 0.0, 0.4, 0.0, 0.0, 1.0, 0.0, p, cm.usable_distance_m, 0.0)
    assert stepping == pytest.approx(model.shortfall_beyond([0.4, 0.4], [0.06, 0.3], 0.05).sum(),
                                     rel=0.3)
    assert stepping > 1.5 * model.shortfall_beyond([0.4, 0.4], [0.06, 0.3]).sum()
    t[0, C_HEIGHT + 1] = -0.30
    assert unsafe_risk(t, 0, 0.0, 0.0, 0.4, 0.0, 0.0, 1.0, 0.0, p, cm.usable_distance_m, 0.0) == \
        pytest.approx(model.shortfall_beyond([0.4, 0.4], [0.06, 0.3]).sum(), rel=0.3)


def test_the_shortfall_fit_recovers_its_scale_and_round_trips(tmp_path):
    # Feet that land short by an exponential of scale 0.01 + 0.04 acceleration + 0.02
    # deceleration + 0.5 acceleration x the pair's level change (and long by a narrow one):
    # the fit finds the coefficients; the file keeps them, and one without them loads with
    # none.
    from quadstep.motion_models.foothold_error import (FootholdErrorModel, pair_level_change,
                                                       shortfall)
    rng = np.random.default_rng(3)
    n = 60000
    dv = rng.uniform(-0.8, 0.8, n)
    level = pair_level_change(rng.choice([0.0, 0.05, -0.3], n), rng.choice([0.0, -0.04], n))
    assert set(np.round(level, 3)) == {0.0, 0.04, 0.05}       # a gap's depth counts as none
    b = 0.01 + 0.04 * np.maximum(dv, 0) + 0.02 * np.maximum(-dv, 0) + 0.5 * np.maximum(dv, 0) * level
    short = np.where(rng.random(n) < 0.5, rng.exponential(b), -rng.exponential(0.005, n))
    along = np.where(dv >= 0, -short, short)
    assert_allclose(shortfall(dv, along), short)
    base = FootholdErrorModel([0.02, 0.0, 0.0, 0.0, 0.0, 0.0], {"k": 1}, "laplace")
    fitted = base.with_shortfall(dv, along, level)
    assert_allclose(fitted.shortfall_coef[[0, 1, 2, 3, 5]], [0.01, 0.04, 0.02, 0.0, 0.0], atol=0.004)
    assert_allclose(fitted.shortfall_coef[4], 0.5, rtol=0.15)
    assert_allclose(fitted.coef, base.coef) and fitted.tail == "laplace"
    assert_allclose(fitted.shortfall_beyond([0.5], 0.03), 0.5 * np.exp(-0.03 / 0.03), rtol=0.1)
    # level_only: the level-change terms alone, fitted on the pairs that change level.
    b_level = level * (0.3 + 0.6 * np.maximum(dv, 0))
    short_level = np.where(level > 0, rng.exponential(np.maximum(b_level, 1e-9)), -0.001)
    only = base.with_shortfall(dv, np.where(dv >= 0, -short_level, short_level), level,
                               level_only=True)
    assert np.all(only.shortfall_coef[:3] == 0)
    assert_allclose(only.shortfall_coef[3:], [0.3, 0.6, 0.0], atol=0.05)
    assert np.all(only.shortfall_beyond([0.4, -0.4], 0.02) == 0)        # a pair on its level
    # speed_only: the speed-change terms alone, whatever the level change (b without level).
    b_speed = 0.01 + 0.04 * np.maximum(dv, 0) + 0.02 * np.maximum(-dv, 0)
    short_speed = np.where(rng.random(n) < 0.5, rng.exponential(b_speed), -0.001)
    speed = base.with_shortfall(dv, np.where(dv >= 0, -short_speed, short_speed), level,
                                speed_only=True)
    assert np.all(speed.shortfall_coef[3:] == 0)
    assert_allclose(speed.shortfall_coef[:3], [0.01, 0.04, 0.02], atol=0.004)
    with pytest.raises(UsageError, match="not both"):
        base.with_shortfall(dv, along, level, level_only=True, speed_only=True)
    # with_terms: the lateral and sway coefficients, jointly, the others kept (norms drawn
    # about a known sigma that grows 0.15 m per m/s of the lateral feature and 0.2 m per
    # (m/s)^2 of the CoM's sideways speed squared).
    from quadstep.motion_models.foothold_error import error_features, lateral_feature
    assert_allclose(lateral_feature([0.1, -0.1, 0.0, 0.0], [0.0, 0.0, -0.1, 0.0]),
                    [0.1, 0.1, 0.1, 0.0])
    lateral = rng.choice([0.0, 0.1], n)
    com_vy = rng.uniform(-0.4, 0.4, n)
    X = error_features(dv, np.zeros(n), lateral, np.zeros(n), com_vy)
    assert_allclose(X[:, 7], com_vy ** 2)
    core = FootholdErrorModel([0.02, 0.01, 0.0, 0.0, 0.0, 0.0])
    assert len(core.coef) == 8 and core.coef[7] == 0          # six-feature files load
    norm = (X @ (core.coef + np.array([0, 0, 0, 0, 0.15, 0, 0, 0.2]))) * rng.uniform(0.5, 1.5, n)
    widened = core.with_terms(X, norm, ["lateral_mps", "sway_m2ps2"])
    assert_allclose(widened.coef[[4, 7]], [0.15, 0.2], rtol=0.05)
    assert_allclose(widened.coef[:4], core.coef[:4]) and widened.coef[5:7].sum() == 0
    with pytest.raises(UsageError, match="lateral"):
        core.with_terms(X[lateral == 0], norm[lateral == 0], ["lateral_mps"])
    fitted.save(tmp_path)
    assert_allclose(FootholdErrorModel.load(tmp_path).shortfall_coef, fitted.shortfall_coef)
    base.save(tmp_path)
    assert np.all(FootholdErrorModel.load(tmp_path).shortfall_coef == 0)
    assert np.all(base.shortfall_beyond([0.5, -0.5], 0.0) == 0)
    with pytest.raises(UsageError, match="shortfall"):
        FootholdErrorModel([0.02] * 6, shortfall_coef=(0.01, -0.1, 0.0, 0.0, 0.0, 0.0))


def test_unsafe_risk_keeps_the_feet_further_from_a_gap():
    # With a 2 cm clearance the cheapest plan past the gap puts a foot 2-3 cm from it; pricing
    # the risk (a 3 cm error) slows down a little more and keeps every foot >= 6 cm clear.
    from quadstep.motion_models.foothold_error import FootholdErrorModel
    models = linear_models()
    models.foothold_error = FootholdErrorModel([0.03, 0.0, 0.0, 0.0, 0.0, 0.0])
    for start in (0.75, 0.80, 0.85):
        cm = costmap(lambda x, y: corridor(x, y) | ((x >= start) & (x <= start + 0.1)))
        nearest = {}
        for weight in (0.0, 100.0):
            plan = astar_plan(start_state(), (3.0, 0.0), models, cm,
                              Config(horizon=5, min_foot_clearance_m=0.02, foot_weight_per_m=0.0,
                                     unsafe_risk_weight=weight))
            assert plan.depth == 5
            nearest[weight] = clearance_of(cm, plan.footholds_W).min()
        assert nearest[0.0] <= 0.03 + 1e-9 and nearest[100.0] >= 0.06 - 1e-9


def test_the_risk_prices_the_lateral_command_of_the_footstep_before():
    # The black box's sideways answer outlasts a lateral command by a footstep: the error
    # model's lateral feature is the larger of a footstep's lateral command and the one
    # before it. With the previous command lateral (the start's v_ref) the same forward plan
    # prices its first footstep's risk higher, and only the first: the later ones follow
    # straight commands.
    from quadstep.motion_models.foothold_error import FootholdErrorModel
    models = linear_models()
    models.foothold_error = FootholdErrorModel([0.01, 0.0, 0.0, 0.0, 0.3, 0.0])
    for start in (0.80, 0.85):
        cm = costmap(lambda x, y: corridor(x, y) | ((x >= start) & (x <= start + 0.1)))
        plans = []
        for vy in (0.0, 0.1):
            state = PlannerState.from_feet_rel_B(
                [0.0, 0.0], 0.0, FEET, v_com_B=[1.0, 0.0, 0.0], v_com_prev_B=[1.0, 0.0, 0.0],
                v_ref=[1.0, vy, 0.0], v_ref_prev=[1.0, 0.0, 0.0], next_swing_diagonal=0)
            plans.append(astar_plan(state, (3.0, 0.0), models, cm,
                                    Config(horizon=5, min_foot_clearance_m=0.02,
                                           foot_weight_per_m=0.0, unsafe_risk_weight=100.0)))
        straight, after_lateral = plans
        assert_allclose(straight.commands, after_lateral.commands)
        assert after_lateral.step_costs[0] > straight.step_costs[0] + 1.0
        assert_allclose(after_lateral.step_costs[1:], straight.step_costs[1:])


def test_unsafe_risk_is_off_without_an_error_model():
    # A model set without a foothold error model has no risk to price: the same plan as
    # with the price at zero.
    cm = costmap(lambda x, y: corridor(x, y) | ((x >= 0.80) & (x <= 0.90)))
    plans = [astar_plan(start_state(), (3.0, 0.0), linear_models(), cm,
                        Config(horizon=5, unsafe_risk_weight=w)) for w in (0.0, 50.0)]
    assert_allclose(plans[0].commands, plans[1].commands)
    assert_allclose(plans[0].step_costs, plans[1].step_costs)


def test_fall_risk_is_the_tables_rate_for_the_deeper_step_down_and_the_speed():
    # The compiled look-up against motion_models.fall_risk.FallRiskTable.rate, on a
    # successor row whose feet step down 3 and 8 cm, and level; at three CoM speeds.
    from quadstep.motion_models.fall_risk import FallRiskTable
    from quadstep.planning.astar import _parameters
    from quadstep.planning.footholds import fall_risk
    from quadstep.planning.layout import C_HEIGHT, N_COLUMNS
    table = FallRiskTable([-0.001, 0.02, 0.06, 0.2], [-1.0, 0.5, 0.8, 2.0],
                          np.arange(9).reshape(3, 3) / 100.0)
    config = Config()
    p = _parameters(config, make_action_set([0.0, 0.5, 1.0]), 0.05, 0.12, None, None, table)
    t = np.zeros((1, N_COLUMNS))
    for h_a, h_b, deeper in ((0.0, 0.0, 0.0), (0.03, 0.0, 0.03), (0.03, 0.08, 0.08),
                             (0.0, 0.30, 0.0)):          # 30 cm: into a gap, not a step down
        t[0, C_HEIGHT], t[0, C_HEIGHT + 1] = 0.0, 0.0   # the feet land at 0 from h_a, h_b
        for v in (0.2, 0.6, 1.0):
            assert fall_risk(t, 0, h_a, h_b, v, p) == pytest.approx(table.rate(deeper, v)[0])
    assert table.rate(0.08, 1.0)[0] == pytest.approx(0.08)
    assert table.rate(0.03, 0.6)[0] == pytest.approx(0.04)


def test_fall_risk_slows_the_step_down_it_prices():
    # A step down of 8 cm at x = 0.7: a table that makes deep steps at >= 0.8 m/s fall one
    # time in two has the planner step down slower than without it.
    from quadstep.motion_models.fall_risk import FallRiskTable
    cm = step_up_costmap(edge_x=0.70, height=-0.08)
    rates = np.zeros((3, 3))
    rates[2, 2] = 0.5
    models = linear_models(momentum=0.3)
    models.fall_risk = FallRiskTable([-0.001, 0.02, 0.06, 0.2], [-1.0, 0.5, 0.8, 2.0], rates)

    def speed_stepping_down(weight):
        plan = astar_plan(start_state(speed=1.0), (2.5, 0.0), models, cm,
                          Config(horizon=5, fall_risk_weight=weight))
        assert plan.depth == 5
        v = np.concatenate([[1.0], plan.com_velocities_B[:-1, 0]])
        steps = [k for k, foot, lift, xy in swing_moves(plan, start_state(speed=1.0))
                 if lift[0] < 0.70 < xy[0]]
        assert steps
        return max(v[k] for k in steps)

    assert speed_stepping_down(0.0) >= 0.8
    assert speed_stepping_down(100.0) < 0.8


def test_hinged_models_saturate_the_response_to_a_speed_change():
    # From a CoM at 0.0 m/s, the linear part gives the next vx 0.7 * command; past a change
    # of 0.5 m/s the hinge takes 0.7 per m/s off again: 0.35 for every command above 0.5.
    models = hinged_models()
    z = np.zeros(20)
    commands = np.array([[0.2, 0, 0], [0.5, 0, 0], [0.8, 0, 0], [1.0, 0, 0]])
    y = models.predict_actions(z, commands)
    assert_allclose(y[:, 5], [0.14, 0.35, 0.35, 0.35], atol=1e-12)
    assert_allclose(y[:, 0], STEP_S * np.array([0.14, 0.35, 0.35, 0.35]), atol=1e-12)
    # Braking from 0.8 m/s to 0.0: dv = -0.8, 0.6 m/s past the 0.2 knot -> the feet 6 cm on.
    z[0] = 0.8
    brake = models.predict_actions(z, np.zeros((1, 3)))[0]
    plain = linear_models(momentum=0.3).predict_actions(z, np.zeros((1, 3)))[0]
    assert brake[3] - plain[3] == pytest.approx(0.06)
    # The planner's form is the same function.
    rng = np.random.default_rng(5)
    X = rng.uniform(-1, 1, (40, 20))
    form = models.polynomial
    dv = X[:, 6] - X[:, 0]
    H = np.column_stack([np.maximum(dv - 0.2, 0), np.maximum(dv - 0.5, 0),
                         np.maximum(-dv - 0.2, 0), np.maximum(-dv - 0.5, 0)])
    assert_allclose(models.predict_inputs(X), form.bias[0] + X @ form.weights[0] + H @ form.hinge[0],
                    atol=1e-12)


def test_a_model_set_has_one_set_of_hinge_knots():
    specs = {name: spec for name, spec in hinged_models_specs().items()}
    specs["cvm"] = dict(specs["cvm"], speed_change_knots=[0.3, 0.5])
    with pytest.raises(UsageError, match="speed_change_knots differ"):
        MotionModelSet(specs, "hinged")
    specs["cvm"] = dict(specs["cvm"], speed_change_knots=[0.5, 0.3])
    with pytest.raises(UsageError, match="increasing"):
        MotionModelSet(specs, "hinged")


def hinged_models_specs() -> dict:
    models = hinged_models()
    return {name: {"kind": "linear", "inputs": m.inputs, "speed_change_knots": m.knots.tolist(),
                   "coef": m.coef.tolist(), "intercept": m.intercept.tolist()}
            for name, m in models.models.items()}


def test_the_escape_search_finds_a_run_up_that_the_normal_search_cannot_see():
    # At rest with the front feet just before a 0.3 m unsafe band: a swing foot crosses it
    # only at speed (the feet move 2 STEP_S v, v = half the CoM's speed plus half the
    # command), so the robot must back off and accelerate. At N = 5 the best node is the
    # start stepping in place, which ends the search: a stop. The escape search (deeper, and
    # stepping in place a duplicate like any other) finds the run-up, and its plan's feet
    # land beyond the band, none in it.
    band = lambda x, y: corridor(x, y) | ((x >= 0.32) & (x <= 0.62))  # noqa: E731
    cm = costmap(band)
    models = linear_models(momentum=0.5)
    config = Config(horizon=5, forward_speed_min_mps=-0.2, reverse_max_speed_mps=0.3,
                    escape_horizon=14, escape_time_budget_s=10.0)
    start = start_state(speed=0.0)
    planner = AStarPlanner(models, config)
    normal = planner.plan(start, (3.0, 0.0), cm)
    assert_allclose(normal.first_command, 0.0)
    escape = planner.plan(start, (3.0, 0.0), cm, escape=True)
    assert escape.depth > 5
    assert escape.first_command[0] < 0.0                         # it backs off first
    assert np.all(clearance_of(cm, escape.footholds_W) >= 0.05 - 1e-9)
    assert escape.footholds_W[-1, :, 0].max() > 0.62              # and crosses
