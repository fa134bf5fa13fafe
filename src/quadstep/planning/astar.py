"""The paper's A* variant over discrete velocity commands (Section III-B, Algorithm 1).

Plain numpy, no Drake. A node is the state of equation (1) (`PlannerState`) at a
touchdown plus its depth (footsteps from the start). Expanding a node predicts all M
successors at once, one per action of the action set, with the learned models
(equations (3)-(5)): one vectorised prediction (`models.predict`, or its affine form,
below) and one vectorised costmap look-up (the FootCostmap's grids read in place, or
`costmap.query` for other objects) per expansion; no per-successor Python work until a
successor is popped.

Successors
    The CoM and the swinging diagonal's feet move by the predicted base-frame
    displacements rotated into the world with the node's yaw (eqs. (3), (4)); the
    stance diagonal stays; the new feet relative to the CoM come from eq. (5) with the
    new yaw. A successor is kept only if both predicted swing footholds are known, safe,
    at least `min_foot_clearance_m` from the nearest unsafe cell (plus, optionally,
    `clearance_per_speed_change_s` times the difference between the command and the CoM's
    forward speed) and, optionally (all off by default), at most
    `max_foot_height_change_m` above or below where that foot was, and, for a foot that
    steps up by more than `step_up_height_m`, also usable `step_up_margin_m` behind it
    (with `step_up_margin_feet` "both", only where both swing feet step up); and, where a
    swing foot changes level by more than `step_up_height_m`, only if the forward command is
    within `level_change_max_speed_change_mps` of the CoM's forward speed.
    Nothing unsafe is ever returned: when the start has no safe successor the plan is
    empty, its `first_command` is zero and its status "no_safe_step". The CoM itself is not
    checked (as in the original implementation): only footholds touch the terrain.

Duplicates
    The key is (CoM cell at `com_resolution_m`, [yaw cell at `yaw_resolution_rad`],
    command), packed in one int; the visited set V is a Python set. A popped successor
    whose key is in V is dropped. The open list is a heapq of batches (the safe
    successors of one expansion in f order; a batch sits in the heap through its
    cheapest unpopped member): an open-list duplicate is therefore kept only if it is
    cheaper, because the cheaper of two same-key entries is popped first and closes the
    key (lazy deletion instead of a decrease-key). No linear scans.
    One exception: a successor with the key of its own parent (stepping in place with
    the same command, e.g. 0 at rest) could repeat that step to the horizon, so when it
    is popped it ends the search like a depth-N node (status "horizon", fewer than N
    commands). Without it, standing still would always be pruned and a robot blocked
    ahead could only creep on.

Cost (the weights are PlannerConfig fields)
    g(n) = sum over its footsteps of  step_cost + foot_weight_per_m * sum over the two
           swing feet of max(0, d_max - d)            (d: distance to the nearest unsafe cell)
           [+ steer_cost if its command has a lateral or yaw-rate component]
    h(n) = goal_weight_per_m * |p_com(n) - goal|       (xy, metres)
           [+ heading_weight_per_rad * |bearing to the goal - yaw| * min(1, |p - goal| /
              heading_ramp_m)]
    f = g + h; the open list is ordered by f.
    Weights: step_cost 1, goal_weight 100 /m (the original implementation's G and H),
    the paper's foot term with d_max 0.12 m and foot_weight 5 /m (the original's 500 makes
    dead ends; its final experiments switched the term off: PlannerConfig). The bracketed
    terms are ours, for action sets with yaw rates (0 in the paper). The paper's "cost of
    the first step" (cumulative cost, Table II) is `Plan.first_step_cost` = g of the first
    footstep.

Admissibility, honestly
    h is not admissible. An admissible h for "reach the goal in the fewest footsteps"
    would be step_cost * |p - goal| / s_max with s_max the longest CoM displacement per
    step (about 0.28 m at 1 m/s), i.e. about 3.6 per metre; h uses 100 per metre, about
    30 times more. The search is therefore a strongly greedy weighted A*: it dives towards
    the goal at the speed that makes most progress and backtracks only when footholds
    are unsafe or costly. That is what makes it fast (N expansions on open ground) and
    what the paper's replanning times imply; the price is that the plan returned is not
    guaranteed to minimise f among all safe N-step sequences. Within that greedy order
    the foot term still trades progress against margin: 1 cm of margin deficit on one
    foot costs 0.05 at the default weight, as much as 0.5 mm of progress (a tie-breaker;
    at the original's 500, as much as 5 cm). The horizon also makes this a
    bounded-depth search: a depth-N node is a "goal" of the search, and N-step
    lookahead is myopic (a plan may end at speed just before an obstacle; the receding
    horizon then brakes in time only if N steps cover the braking distance, see
    tests/test_planning.py). Near the goal h is nearly flat and the search turns into
    breadth-first over short sequences; were the goal disc out of reach (a model with
    lateral drift and forward-only actions) that would cost up to the time budget at
    every replan near the goal: hence the along-heading goal test (below).

Stopping and "best"
    - status "goal": a popped node's CoM is within `goal_tolerance_m` of the goal (or,
      with `goal_lateral_tolerance_m` > 0, within it along the heading and that much
      across; by default (-1) that is infinite for a forward-only action set, which cannot
      correct a sideways offset, and 0 otherwise); when the start already is at the goal,
      the plan is empty and `first_command` zero;
    - status "horizon": a node of depth N (or stepping in place, above) is popped: the
      plan leads to it (the lowest f among the open nodes at that moment);
    - status "time_budget": `time_budget_s` ran out, and status "exhausted": the open
      list emptied before depth N (every branch reached an unsafe step or a duplicate).
      In both the plan leads to the best node generated: the deepest one, ties broken by
      the lowest f (the longest sequence of footholds known to be safe);
    - status "no_safe_step": the start has no safe successor: empty plan, zero command.
    The last level (depth N - 1 to N) keeps only its cheapest safe successor, since
    popping any depth-N node ends the search.

Faster paths
    `linearize(models)` probes a model set once; when its predictions are affine in its
    inputs (the paper's multivariate linear regression) it returns `AffineMotionModels`.
    Then the whole successor table of an expansion (M rows; 20 columns: new CoM pose,
    footholds, their grid cells, the duplicate-key cells, the action, the offset to the
    goal) is P(yaw) + z @ Q(yaw) with P, Q precomputed once per action set, i.e. two
    small products, exact to rounding. Any other object with `.predict` takes the generic
    path (one predict call and one product per expansion); both give the same plans
    (tests). A FootCostmap's grids are read with `take` on flat views (the last
    costmap's views are memoised); any other object with `.query` is queried instead.
"""

import dataclasses as dc
import functools
import gc
import heapq
import math
import time
import typing
import weakref

import numpy as np

from quadstep.motion_models.terrain import base_features as terrain_base_features
from quadstep.planning.actions import ActionSet, action_set_from_config
from quadstep.planning.state import DIAGONAL_FEET, PlannerState

DIAGONAL_FEET_LIST = DIAGONAL_FEET.tolist()

STATUSES = ("goal", "horizon", "time_budget", "exhausted", "no_safe_step")
# Plan.status_code: 0 for "none" (no plan yet: PlannerSystem's initial value), else 1 + index.
NO_PLAN = "none"


@dc.dataclass
class Plan:
    """The result of one search.

    Attributes:
        commands: (k, 3) velocity commands (vx, vy, yaw_rate), one per planned footstep;
            only commands[0] is sent (k = 0: send `first_command`, a stop).
        com_poses_W: (k, 3) predicted CoM x, y, yaw after each footstep.
        footholds_W: (k, 2, 2) predicted world x, y of the swing pair's feet per footstep.
        swing_diagonals: (k,) the diagonal that swings at each footstep (0: FL+RR, 1: FR+RL).
        com_velocities_B: (k, 3) predicted CoM velocity at each touchdown (base frame).
        step_costs: (k,) each footstep's contribution to g.
        first_step_cost: step_costs[0] (0 when k = 0): the paper's per-replan cost.
        cost: f = g + h of the node that the plan leads to.
        expansions: nodes expanded.
        planning_time_ms: wall-clock time of the search.
        status: one of STATUSES (see the module docstring), or "none" (no plan yet).
        replan_index: PlannerSystem's count of replans (1 for the first; 0: no plan yet).
        time_s: the simulation time of the replan (PlannerSystem; NaN otherwise).
    """
    commands: np.ndarray
    com_poses_W: np.ndarray
    footholds_W: np.ndarray
    swing_diagonals: np.ndarray
    com_velocities_B: np.ndarray
    step_costs: np.ndarray
    first_step_cost: float
    cost: float
    expansions: int
    planning_time_ms: float
    status: str
    replan_index: int = 0
    time_s: float = math.nan

    def __post_init__(self):
        # Read-only arrays, so that copies can share them (below).
        for field in ("commands", "com_poses_W", "footholds_W", "swing_diagonals",
                      "com_velocities_B", "step_costs"):
            value = getattr(self, field)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    def __deepcopy__(self, memo):
        # A Plan is a value whose arrays are read-only: a copy shares them. The planner
        # holds its Plan in the Context, which Drake copies at every unrestricted update
        # (each stance poll); deep-copying the arrays took 6 % of a traversal's time.
        return dc.replace(self)

    @property
    def status_code(self) -> int:
        """0 for "none", else 1 + the status's index in STATUSES (for numeric logs)."""
        return 0 if self.status == NO_PLAN else 1 + STATUSES.index(self.status)

    @classmethod
    def empty(cls, status: str = NO_PLAN) -> "Plan":
        """A plan without footsteps (its first_command is a stop)."""
        return _empty_plan(status, 0, time.perf_counter())

    @property
    def first_command(self) -> np.ndarray:
        """The command to send now: commands[0], or zero for an empty plan."""
        return self.commands[0].copy() if len(self.commands) else np.zeros(3)

    @property
    def depth(self) -> int:
        return len(self.commands)


# ----------------------------------------------------------------------------------------
# Affine fast path

@dc.dataclass
class AffineMotionModels:
    """A motion model set whose prediction is affine: y = b + z @ W (see linearize).

    z = (v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B) (20,), y = (com
    displacement (3), foot displacement (2), com velocity (3)) (8,).
    """
    source: typing.Any
    weights: np.ndarray   # (20, 8)
    bias: np.ndarray      # (8,)
    # Memo of the search's per-action-set maps (see _affine_maps); not part of the value.
    _maps: dict = dc.field(default_factory=dict, repr=False, compare=False)

    def predict(self, v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B):
        return self.source.predict(v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B)


_INPUT_SLICES = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 20))


def _predict_stacked(models, z: np.ndarray) -> np.ndarray:
    pred = models.predict(*(z[:, s] for s in _INPUT_SLICES))
    return np.concatenate([np.asarray(pred.com_displacement_B, float).reshape(len(z), 3),
                           np.asarray(pred.foot_displacement_B, float).reshape(len(z), 2),
                           np.asarray(pred.com_velocity_B, float).reshape(len(z), 3)], axis=1)


def linearize(models, seed: int = 0, tolerance: float = 1e-9):
    """`AffineMotionModels` if `models.predict` is affine in its inputs, else `models`.

    Two predict calls: the 21 points 0, e_1..e_20 identify b and W; 64 random points
    (drawn from a generator seeded with `seed`) check them.
    """
    if isinstance(models, AffineMotionModels):
        return models
    try:
        basis = np.vstack([np.zeros(20), np.eye(20)])
        y = _predict_stacked(models, basis)
        bias, weights = y[0], y[1:] - y[0]
        z = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, 20))
        error = np.max(np.abs(_predict_stacked(models, z) - (bias + z @ weights)))
    except Exception:
        return models
    scale = 1.0 + np.max(np.abs(weights)) + np.max(np.abs(bias))
    if not np.isfinite(error) or error > tolerance * scale:
        return models
    return AffineMotionModels(source=models, weights=weights, bias=bias)


@dc.dataclass
class QuadraticMotionModels:
    """A motion model set whose prediction is a quadratic polynomial in its inputs:
    y_o = b_o + z @ W[:, o] + z @ Q[o] @ z (see quadratize), e.g. the "poly2" variant.

    z = (v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B) (20,); y as in
    AffineMotionModels. Within one expansion only v_ref (the action, z[6:9]) changes, so
    the M predictions are y(z_c) + A @ G(z_c) + q(A), with z_c the node's inputs with
    v_ref = 0, G the gradient in v_ref at z_c and q(A) the action-only quadratic terms
    (memoised per action set): three small products instead of M feature expansions.
    """
    source: typing.Any
    bias: np.ndarray      # (8,)
    weights: np.ndarray   # (20, 8)
    quad: np.ndarray      # (8, 20, 20), symmetric in its last two axes
    _action_terms: dict = dc.field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        # (20, 8, 20): quad with outputs in the middle, for z @ (.) -> (8, 20) products.
        self._quad_zoz = np.ascontiguousarray(self.quad.transpose(1, 0, 2))
        self._quad_actions = np.ascontiguousarray(self.quad[:, 6:9, :])   # (8, 3, 20)
        self._weights_actions = self.weights[6:9]                           # (3, 8)

    def predict(self, v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B):
        return self.source.predict(v_com_B, v_com_prev_B, v_ref, v_ref_prev, feet_rel_B)

    def predict_actions(self, z_common: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """(M, 8) predictions for each row of `commands` (M, 3) as v_ref, the other inputs
        being z_common (20,) (whose v_ref entries are ignored)."""
        z = np.array(z_common, float)
        z[6:9] = 0.0
        key = id(commands)
        memo = self._action_terms.get(key)
        if memo is None or memo[0] is not commands:
            A = np.asarray(commands, float)
            memo = (commands, np.einsum("mi,oij,mj->mo", A, self.quad[:, 6:9, 6:9], A))
            self._action_terms[key] = memo
        y_common = self.bias + z @ self.weights + np.einsum("i,ioj,j->o", z, self._quad_zoz, z)
        gradient = self._weights_actions + 2.0 * (self._quad_actions @ z).T    # (3, 8)
        return y_common + commands @ gradient + memo[1]


def quadratize(models, seed: int = 0, tolerance: float = 1e-9):
    """`QuadraticMotionModels` if `models.predict` is a polynomial of degree at most two in
    its inputs, else None (fast_models prefers `linearize` for affine ones).

    Probes 0, +-e_i and e_i + e_j (i < j) to identify b, W and Q, then checks them on 64
    random points (drawn from a generator seeded with `seed`).
    """
    if isinstance(models, QuadraticMotionModels):
        return models
    try:
        eye = np.eye(20)
        i, j = np.triu_indices(20, 1)
        points = np.vstack([np.zeros(20), eye, -eye, eye[i] + eye[j]])
        y = _predict_stacked(models, points)
        y0, yp, ym, yij = y[0], y[1:21], y[21:41], y[41:]
        weights = (yp - ym) / 2.0                       # (20, 8)
        diagonal = (yp + ym) / 2.0 - y0                 # (20, 8): Q_ii
        quad = np.zeros((8, 20, 20))
        quad[:, np.arange(20), np.arange(20)] = diagonal.T
        # y(e_i + e_j) = y0 + W_i + W_j + Q_ii + Q_jj + 2 Q_ij
        off = (yij - y0 - weights[i] - weights[j] - diagonal[i] - diagonal[j]) / 2.0
        quad[:, i, j] = off.T
        quad[:, j, i] = off.T
        z = np.random.default_rng(seed).uniform(-1.0, 1.0, (64, 20))
        expected = y0 + z @ weights + np.einsum("ni,oij,nj->no", z, quad, z)
        error = np.max(np.abs(_predict_stacked(models, z) - expected))
    except Exception:
        return None
    scale = 1.0 + np.max(np.abs(weights)) + np.max(np.abs(quad)) + np.max(np.abs(y0))
    if not np.isfinite(error) or error > tolerance * scale:
        return None
    return QuadraticMotionModels(source=models, bias=y0, weights=weights, quad=quad)


def fast_models(models):
    """The fastest exact form of a model set for the search: AffineMotionModels,
    QuadraticMotionModels, or the model set itself."""
    affine = linearize(models)
    if isinstance(affine, AffineMotionModels):
        return affine
    quadratic = quadratize(models)
    return quadratic if quadratic is not None else models


# ----------------------------------------------------------------------------------------
# Costmap look-up

@dc.dataclass
class _RawCostmap:
    """A FootCostmap's grids flattened (views, no copies) for vectorised look-ups."""
    origin_xy: typing.Tuple[float, float]
    inv_resolution: float
    shape: typing.Tuple[int, int]
    usable_distance_m: np.ndarray   # flat: distance where known and safe, <= 0 elsewhere
    height_m: np.ndarray            # flat heights
    grid_size: np.ndarray           # (4,) uint64: nx, ny, nx, ny
    grid_last: np.ndarray           # (4,) uint64: nx - 1, ny - 1, nx - 1, ny - 1
    flatten: np.ndarray             # (4, 2) int64: cells (A x, A y, B x, B y) -> flat A, B
    height_grid: np.ndarray         # (nx, ny), for scalar look-ups
    border_max_m: float             # the largest usable distance on the window's border

    def height_at(self, x: float, y: float) -> float:
        """One point's height (NaN outside the window)."""
        ix = math.floor((x - self.origin_xy[0]) * self.inv_resolution + 0.5)
        iy = math.floor((y - self.origin_xy[1]) * self.inv_resolution + 0.5)
        if 0 <= ix < self.shape[0] and 0 <= iy < self.shape[1]:
            return self.height_grid.item(ix, iy)
        return math.nan


def _distance_implies_safe(costmap) -> bool:
    """True for costmaps whose distance_m is 0 on unsafe cells, unknown cells being unsafe
    (quadstep's FootCostmap, GridFootCostmap): there distance > 0 means known and safe."""
    if getattr(costmap, "distance_implies_safe", False):
        return True
    if _FOOT_COSTMAP_TYPE[0] is None:
        try:
            from quadstep.perception.grid import FootCostmap
        except ImportError:  # pragma: no cover
            FootCostmap = ()
        _FOOT_COSTMAP_TYPE[0] = FootCostmap
    return isinstance(costmap, _FOOT_COSTMAP_TYPE[0])


_FOOT_COSTMAP_TYPE = [None]


@functools.lru_cache(maxsize=16)
def _grid_constants(nx: int, ny: int):
    """(grid_size, grid_last, flatten) of a grid shape (see _RawCostmap), read-only."""
    size = np.array([nx, ny, nx, ny], dtype=np.uint64)
    last = size - np.uint64(1)
    flatten = np.array([[ny, 0], [1, 0], [0, ny], [0, 1]], dtype=np.int64)
    for a in (size, last, flatten):
        a.setflags(write=False)
    return size, last, flatten


_RAW_MEMO = [None, None]   # [weak reference to the last costmap seen, its _RawCostmap]


def _raw_costmap(costmap) -> typing.Optional[_RawCostmap]:
    """The grids of a FootCostmap (duck-typed: geometry (or the costmap itself) with
    origin_xy, resolution; known, unsafe, distance_m, height_m (nx, ny)); None for objects
    that offer only `.query` (the search then calls `.query` once per expansion).
    Memoised for the last costmap seen: consecutive plans often share one. A FootCostmap
    must not be changed in place after it was planned on (perception makes new ones)."""
    ref = _RAW_MEMO[0]
    if ref is not None and ref() is costmap:
        return _RAW_MEMO[1]
    geometry = getattr(costmap, "geometry", costmap)
    try:
        origin = (float(geometry.origin_xy[0]), float(geometry.origin_xy[1]))
        inv_resolution = 1.0 / float(geometry.resolution)
        distance = np.asarray(costmap.distance_m, float)
        height = np.asarray(costmap.height_m, float)
        if _distance_implies_safe(costmap):
            usable = distance
        else:
            known = np.asarray(costmap.known, bool)
            unsafe = np.asarray(costmap.unsafe, bool)
            usable = np.where(known & ~unsafe & (distance > 0), distance, -1.0)
    except (AttributeError, TypeError):
        return None
    if distance.ndim != 2 or height.shape != distance.shape or usable.shape != distance.shape:
        return None
    nx, ny = distance.shape
    border_max = max(usable[0].max(), usable[-1].max(), usable[:, 0].max(), usable[:, -1].max())
    raw = _RawCostmap(origin, inv_resolution, (int(nx), int(ny)), usable.ravel(),
                      height.ravel(), *_grid_constants(int(nx), int(ny)), height,
                      float(border_max))
    try:
        _RAW_MEMO[:] = [weakref.ref(costmap), raw]
    except TypeError:
        pass
    return raw


# ----------------------------------------------------------------------------------------
# The search

# Duplicate keys: CoM cells and yaw cells offset to be positive, packed in one int64:
# x cell 20 bits, y cell 20 bits, yaw cell 14 bits, action 9 bits.
_XY_OFFSET = float(1 << 19)
_YAW_OFFSET = float(1 << 13)
_KEY_WEIGHTS = np.array([1 << 43, 1 << 23, 1 << 9, 1], dtype=np.int64)
_MAX_ACTIONS = 1 << 9

# Each expansion builds one successor table (M, 19), a row per action:
_X, _Y, _YAW = 0, 1, 2    # new CoM pose, world (eq. (4))
_AX, _BX = 3, 5           # the swing pair's new footholds A, B (x, y), world (eq. (3))
_V = 7                    # 7..9: CoM velocity at the next touchdown (CVM)
_GA, _GB = 10, 12         # footholds A, B in grid cells + offset (see astar_plan)
_KEY = 14                 # 14..16: CoM x, y and yaw in key cells (+ offsets); 17: action
_GOAL = 18                # 18, 19: CoM minus goal, times goal_weight_per_m (if > 0)
_COLUMNS = 20
# The table is linear in the predictions Y = (com dx, dy, dyaw, foot dx, dy, v_next (3))
# (base frame) through T(yaw) = T0 + cos(yaw) Tc + sin(yaw) Ts, plus a part linear in the
# node's z_off = (1, px, py, yaw, ax, ay, bx, by, ax - ox, ay - oy, bx - ox, by - oy,
# px - gx, py - gy) (o: the grid's origin, g: the goal).
_N_OFF = 14


@functools.lru_cache(maxsize=64)
def _table_maps(inv_grid: float, inv_com: float, inv_yaw: float, goal_scale: float,
                grid_offset: float):
    """(T (3, 8 * 20): T0, Tc, Ts flattened; Q_off (14, 20)), read-only."""
    t0, tc, ts = (np.zeros((8, _COLUMNS)) for _ in range(3))
    for col, scale in ((_X, 1.0), (_KEY, inv_com), (_GOAL, goal_scale)):  # CoM xy: rows 0, 1
        tc[0, col], tc[1, col + 1] = scale, scale
        ts[1, col], ts[0, col + 1] = -scale, scale
    for col, scale in ((_AX, 1.0), (_BX, 1.0), (_GA, inv_grid), (_GB, inv_grid)):  # feet: 3, 4
        tc[3, col], tc[4, col + 1] = scale, scale
        ts[4, col], ts[3, col + 1] = -scale, scale
    t0[2, _YAW] = 1.0
    t0[2, _KEY + 2] = inv_yaw
    t0[5, _V], t0[6, _V + 1], t0[7, _V + 2] = 1.0, 1.0, 1.0
    q = np.zeros((_N_OFF, _COLUMNS))
    q[0, _GA:_GB + 2] = grid_offset
    q[0, _KEY:_KEY + 2] = _XY_OFFSET
    q[0, _KEY + 2] = _YAW_OFFSET
    q[1, _X], q[1, _KEY] = 1.0, inv_com
    q[2, _Y], q[2, _KEY + 1] = 1.0, inv_com
    q[3, _YAW], q[3, _KEY + 2] = 1.0, inv_yaw
    for i in range(4):
        q[4 + i, _AX + i] = 1.0
        q[8 + i, _GA + i] = inv_grid
    q[12, _GOAL], q[13, _GOAL + 1] = goal_scale, goal_scale
    t = np.stack([t0.ravel(), tc.ravel(), ts.ravel()])
    for a in (t, q):
        a.setflags(write=False)
    return t, q


def _affine_maps(models: AffineMotionModels, commands: np.ndarray, inv_grid, inv_com, inv_yaw,
                 goal_scale, grid_offset):
    """For an affine model: [P | Q] (3, (M + 31) * 20), P (M x 20) and Q (31 x 20) per row
    flattened, with, for z_all = (v_com, v_com_prev, v_ref_prev, feet_rel (17), z_off (14)),
    the table = (P0 + c Pc + s Ps) + z_all @ (Q0 + c Qc + s Qs). Memoised on the model."""
    key = (id(commands), inv_grid, inv_com, inv_yaw, goal_scale, grid_offset)
    cached = models._maps.get(key)
    if cached is not None and cached[0] is commands:
        return cached[1]
    t, q_off = _table_maps(inv_grid, inv_com, inv_yaw, goal_scale, grid_offset)
    weights = models.weights
    w_rest = np.concatenate([weights[0:6], weights[9:20]], axis=0)    # (17, 8)
    action_terms = models.bias + commands @ weights[6:9]              # (M, 8): incl. bias
    m = len(commands)
    p = np.stack([action_terms @ t[i].reshape(8, _COLUMNS) for i in range(3)])
    p[0, :, _KEY + 3] = np.arange(m)       # the action's index, exact in a float
    p = p.reshape(3, m * _COLUMNS)
    q = np.stack([np.vstack([w_rest @ t[i].reshape(8, _COLUMNS),
                             q_off if i == 0 else np.zeros_like(q_off)]).ravel()
                  for i in range(3)])
    if len(models._maps) > 16:
        models._maps.clear()
    pq = np.concatenate([p, q], axis=1)
    pq.setflags(write=False)
    models._maps[key] = (commands, pq)
    return pq


def _usable_at_cells(cell_columns, raw, border_unusable):
    """Usable distances (M, 2) (<= 0: unknown or unsafe) at the footholds A, B given by grid
    columns (M, 4) of cell + offset (see the search), and their flat cell indices (M, 2).

    Cells as unsigned: a point below the window wraps to a huge index, so one comparison
    tests "inside" and one minimum clips."""
    if border_unusable:
        cells = cell_columns.astype(np.int64).view(np.uint64)
        flat = np.minimum(cells, raw.grid_last).view(np.int64) @ raw.flatten
        return raw.usable_distance_m.take(flat), flat
    cells = (cell_columns.astype(np.int64) - 1).view(np.uint64)
    flat = np.minimum(cells, raw.grid_last).view(np.int64) @ raw.flatten
    inside = cells < raw.grid_size
    return (np.where(inside[:, 0::2] & inside[:, 1::2], raw.usable_distance_m.take(flat), -1.0),
            flat)


def _usable_queried(costmap, points_xy, n_rows):
    """What _usable_at_cells gives, from an object with FootCostmap's `.query`; also the
    heights (n_rows, 2)."""
    q = costmap.query(points_xy.reshape(-1, 2))
    usable = np.where(np.asarray(q.known) & ~np.asarray(q.unsafe),
                      np.asarray(q.distance_m, float), -1.0).reshape(n_rows, 2)
    return usable, np.asarray(q.height_m, float).reshape(n_rows, 2)


def _usable_behind(table, costmap, raw, margin, c, s, border_unusable) -> np.ndarray:
    """(M, 2) usable distance of the points `margin` behind the swing footholds of a
    successor table, along the heading (c, s)."""
    if raw is None:
        return _usable_queried(costmap, table[:, _AX:_BX + 2] - margin * np.array([c, s, c, s]),
                               len(table))[0]
    back = margin * raw.inv_resolution
    return _usable_at_cells(table[:, _GA:_GB + 2] - (back * c, back * s, back * c, back * s),
                            raw, border_unusable)[0]


def _correct_for_terrain(table, costmap, raw, border_unusable, feet_h, swing, maps,
                         commands_vx_col, coefficients, t_maps):
    """The successor table with the terrain correction applied (a new array), or the same
    table when no successor changes level and the stance pair stands level."""
    if raw is not None:
        _, flat = _usable_at_cells(table[:, _GA:_GB + 2], raw, border_unusable)
        h_to = raw.height_m.take(flat)
    else:
        h_to = np.asarray(costmap.query(table[:, _AX:_BX + 2].reshape(-1, 2)).height_m,
                          float).reshape(-1, 2)
    a, b = DIAGONAL_FEET_LIST[swing]
    c, d = DIAGONAL_FEET_LIST[1 - swing]
    base = terrain_base_features(h_to - (feet_h[a], feet_h[b]), feet_h[c] - feet_h[d])
    if not base.any():
        return table
    w_level, w_speed = maps
    correction = base @ w_level + (base * commands_vx_col) @ w_speed      # (M, 8)
    return table + correction @ np.dot(coefficients, t_maps).reshape(8, _COLUMNS)


def _at_goal(dx: float, dy: float, yaw: float, tolerance: float, lateral_tolerance: float) -> bool:
    """Within `tolerance` of the goal (dx, dy: goal minus CoM, world), or, with a lateral
    tolerance > 0, within `tolerance` along the heading and `lateral_tolerance` across."""
    if dx * dx + dy * dy <= tolerance * tolerance:
        return True
    if lateral_tolerance <= 0.0:
        return False
    c, s = math.cos(yaw), math.sin(yaw)
    return abs(c * dx + s * dy) <= tolerance and abs(c * dy - s * dx) <= lateral_tolerance


def _empty_plan(status, expansions, t0) -> Plan:
    return Plan(commands=np.zeros((0, 3)), com_poses_W=np.zeros((0, 3)),
                footholds_W=np.zeros((0, 2, 2)), swing_diagonals=np.zeros(0, int),
                com_velocities_B=np.zeros((0, 3)), step_costs=np.zeros(0),
                first_step_cost=0.0, cost=0.0, expansions=expansions,
                planning_time_ms=(time.perf_counter() - t0) * 1e3, status=status)


def astar_plan(start: PlannerState, goal_xy, models, costmap, config, *,
               goal_tolerance_m: float = 0.05, d_max_m: float = 0.12,
               actions: typing.Optional[ActionSet] = None, terrain=None) -> Plan:
    """Plans up to `config.horizon` footsteps of velocity commands from `start` to `goal_xy`.

    Args:
        start: the robot's state at this full-stance touchdown.
        goal_xy: (2,) CoM goal in the world frame.
        models: a MotionModelSet (or anything with its `.predict`), or the
            `AffineMotionModels` that `linearize(models)` returns (faster).
        costmap: a FootCostmap (its grids are read directly), or anything with
            FootCostmap's `.query` (called once per expansion).
        config: a PlannerConfig (horizon, weights, thresholds, time budget, actions).
        goal_tolerance_m: a CoM this close to the goal has reached it (the scenario's).
        d_max_m: the foot term's margin (the costmap config's d_max).
        actions: the action set; default `action_set_from_config(config)`.
        terrain: a motion_models.terrain.TerrainCorrection to apply to each predicted
            footstep from the costmap's heights (None: the flat-ground models alone).

    Returns:
        A Plan; see the module docstring for its status and what "best" means.
    """
    # The cyclic garbage collector is paused during the search (and restored, also on an
    # error): a collection triggered by the search's allocations can take 10 ms with many
    # live objects in the process, which would land inside a replan. The search's own
    # objects hold no cycles, so it leaves nothing for the collector.
    enabled = gc.isenabled()
    gc.disable()
    try:
        return _astar_plan(start, goal_xy, models, costmap, config, goal_tolerance_m, d_max_m,
                           actions, terrain)
    finally:
        if enabled:
            gc.enable()


def _astar_plan(start, goal_xy, models, costmap, config, goal_tolerance_m, d_max_m, actions,
                terrain=None):
    t0 = time.perf_counter()
    deadline = t0 + config.time_budget_s
    if actions is None:
        actions = action_set_from_config(config)
    commands, commands_list = actions.commands, actions.commands_list
    n_actions = len(commands_list)
    if n_actions > _MAX_ACTIONS:
        raise ValueError(f"at most {_MAX_ACTIONS} actions, got {n_actions}")
    all_rows = range(n_actions)
    goal_x, goal_y = float(goal_xy[0]), float(goal_xy[1])
    horizon = int(config.horizon)
    clearance = float(config.min_foot_clearance_m)
    max_dh = float(config.max_foot_height_change_m)
    check_height = max_dh < math.inf
    step_up_margin = float(config.step_up_margin_m)
    clearance_per_mps = float(config.clearance_per_speed_change_s)
    commands_vx = commands[:, 0]
    step_up_height = float(config.step_up_height_m)
    step_up_both = config.step_up_margin_feet == "both"
    # The terrain correction, per swing diagonal (FL+RR: side +1, FR+RL: -1), in
    # TerrainCorrection.side_maps's form.
    correct_terrain = terrain is not None
    if correct_terrain:
        terrain_maps = [terrain.side_maps(1.0), terrain.side_maps(-1.0)]   # per diagonal
        commands_vx_col = commands[:, :1]
    level_change_dv = float(config.level_change_max_speed_change_mps)
    limit_level_changes = level_change_dv < math.inf
    track_heights = (check_height or step_up_margin > 0.0 or correct_terrain
                     or limit_level_changes)
    step_cost = float(config.step_cost)
    w_goal = float(config.goal_weight_per_m)
    w_foot = float(config.foot_weight_per_m)
    limit_from_rest = bool(config.limit_start_from_rest)
    # Backward commands (the models' data has none: they extrapolate) only near rest.
    reverse = commands[:, 0] < 0.0
    any_reverse = bool(reverse.any())
    reverse_speed = float(config.reverse_max_speed_mps)
    foot_weights = np.array([-w_foot, -w_foot])
    foot_cost_zero = step_cost + 2.0 * w_foot * d_max_m
    # The heading term steers only an action set that can turn.
    w_heading = float(config.heading_weight_per_rad) if np.any(commands[:, 2] != 0.0) else 0.0
    heading_ramp = max(float(config.heading_ramp_m), 1e-9)
    # Per action: steer_cost if it has a lateral or yaw-rate component (a (M,) array).
    steer = float(config.steer_cost) * np.any(commands[:, 1:] != 0.0, axis=1)
    steer_list = steer.tolist()
    any_steer = bool(np.any(steer))

    def step_cost_of(clear_pair, row) -> float:
        """g's increment of one footstep from its swing pair's clearances (2,) and its
        action's row."""
        da, db = clear_pair.tolist()
        return (step_cost + steer_list[row]
                + w_foot * (max(0.0, d_max_m - da) + max(0.0, d_max_m - db)))

    def heading_h(gx, gy, yaw):
        """h's heading term (arrays): w_heading * |bearing to the goal - yaw|, faded in
        over the last heading_ramp_m (the bearing is meaningless at the goal); (gx, gy):
        CoM minus goal, scaled by goal_scale."""
        distance = np.hypot(gx, gy) / goal_scale
        error = np.angle(np.exp(1j * (np.arctan2(-gy, -gx) - yaw)))
        return w_heading * np.abs(error) * np.minimum(1.0, distance / heading_ramp)

    x0, y0, yaw0 = float(start.p_com_W[0]), float(start.p_com_W[1]), float(start.yaw)
    lateral_tolerance = float(config.goal_lateral_tolerance_m)
    if lateral_tolerance < 0:
        # Automatic: a forward-only action set cannot undo a sideways offset, so only the
        # distance along the heading counts (the original implementation's x-only test).
        lateral_tolerance = math.inf if actions.forward_only else 0.0
    if _at_goal(goal_x - x0, goal_y - y0, yaw0, goal_tolerance_m, lateral_tolerance):
        return _empty_plan("goal", 0, t0)

    raw = _raw_costmap(costmap)
    inv_com = 1.0 / float(config.com_resolution_m)
    inv_yaw = 1.0 / config.yaw_resolution_rad if config.yaw_resolution_rad > 0 else 0.0
    # Usable distances are > 0 exactly on known safe cells (<= 0 elsewhere).
    clearance = max(clearance, 1e-12)
    if raw is not None:
        inv_grid, (ox, oy) = raw.inv_resolution, raw.origin_xy
        grid_height = raw.height_m
        # A FootCostmap counts the outside as unsafe, so no border cell is usable: then a
        # point outside the window, clipped onto the border, is rejected without a test.
        border_unusable = raw.border_max_m < clearance
    else:
        inv_grid, ox, oy, border_unusable = 0.0, 0.0, 0.0, False
    # Grid columns hold cell + offset, truncated to an int. Where the border is unusable,
    # offset 0.5 (nearest cell; a point up to a cell outside truncates onto border cell 0,
    # further ones wrap or clip onto the border: all rejected). Else offset 1.5 and a test
    # that the nearest cell, truncated - 1, lies inside.
    grid_offset = 0.5 if border_unusable else 1.5
    # The table's goal columns come scaled by w_goal: their norm is h itself.
    goal_scale = w_goal if w_goal > 0 else 1.0
    affine = isinstance(models, AffineMotionModels)
    quadratic = isinstance(models, QuadraticMotionModels)
    t_terrain = (_table_maps(inv_grid, inv_com, inv_yaw, goal_scale, grid_offset)[0]
                 if correct_terrain else None)
    if affine:
        pq_maps = _affine_maps(models, commands, inv_grid, inv_com, inv_yaw, goal_scale,
                               grid_offset)
        p_size = n_actions * _COLUMNS
        n_z = 17 + _N_OFF
    else:
        t_maps, q_off = _table_maps(inv_grid, inv_com, inv_yaw, goal_scale, grid_offset)
        action_column = np.zeros((n_actions, _COLUMNS))
        action_column[:, _KEY + 3] = np.arange(n_actions)

    feet0 = start.feet_W.ravel().tolist()
    feet_h0 = [math.nan] * 4
    if track_heights:
        if raw is not None:
            feet_h0 = [raw.height_at(feet0[i], feet0[i + 1]) for i in range(0, 8, 2)]
        else:
            feet_h0 = np.asarray(costmap.query(start.feet_W).height_m, float).tolist()
    v_ref0 = start.v_ref.tolist()
    try:
        start_action = commands_list.index(v_ref0)
    except ValueError:
        start_action = 0  # not an action: the key only has to differ in position or yaw
    start_key = ((int(math.floor(x0 * inv_com + _XY_OFFSET)) << 43)
                 + (int(math.floor(y0 * inv_com + _XY_OFFSET)) << 23)
                 + (int(math.floor(yaw0 * inv_yaw + _YAW_OFFSET)) << 9) + start_action)

    # An expanded node: (batch, row, g, feet_W (8 floats), feet heights (4), v_com (3),
    # v_com_prev (3), v_ref (3), swing diagonal NEXT, depth, x, y, yaw).
    nodes = [(-1, -1, 0.0, feet0, feet_h0, start.v_com_B.tolist(), start.v_com_prev_B.tolist(),
              v_ref0, int(start.next_swing_diagonal), 0, x0, y0, yaw0)]
    # A batch: the M successors of one expansion (a row per action):
    # (table (M, 20), clearance (M, 2), heights (M, 2), -, parent's g, f list,
    #  keys list (None on the last level), order: the safe rows by increasing f,
    #  parent node, depth, swing diagonal that moved, parent's key).
    batches = []
    closed = {start_key}
    # Heap entries (f, batch, rank): a batch sits in the heap through its cheapest
    # not-yet-popped member only; popping rank r pushes rank r + 1. A popped key already in
    # `closed` is a duplicate and is skipped: an open-list duplicate survives only if it is
    # popped first, i.e. only if it is cheaper.
    heap = []
    expansions = 0
    status = "exhausted"
    result = None                 # (batch, rank) of the node the plan leads to
    best = (0, math.inf, None)    # the deepest generated node: (depth, f, (batch, rank))
    node, node_id, node_key = nodes[0], 0, start_key

    while True:
        # ---- expand `node`: all M successors at once ----------------------------------
        expansions += 1
        _, _, g, feet, feet_h, v_com, v_com_prev, v_ref, swing, depth, px, py, yaw = node
        c, s = math.cos(yaw), math.sin(yaw)
        a, b = DIAGONAL_FEET_LIST[swing]
        ax, ay, bx, by = feet[2 * a], feet[2 * a + 1], feet[2 * b], feet[2 * b + 1]
        if track_heights:
            ha, hb = feet_h[a], feet_h[b]
        if check_height:
            holds, limits = np.array([(ha if ha == ha else 0.0, hb if hb == hb else 0.0),
                                      (max_dh if ha == ha else math.inf,
                                       max_dh if hb == hb else math.inf)])
        # Eq. (5): the feet relative to the CoM in the base frame.
        feet_rel = []
        for i in (0, 2, 4, 6):
            dx, dy = feet[i] - px, feet[i + 1] - py
            feet_rel += (c * dx + s * dy, c * dy - s * dx)
        z_off = [1.0, px, py, yaw, ax, ay, bx, by, ax - ox, ay - oy, bx - ox, by - oy,
                 px - goal_x, py - goal_y]
        coefficients = (1.0, c, s)
        if affine:
            pq = np.dot(coefficients, pq_maps)
            table = (pq[:p_size].reshape(n_actions, _COLUMNS)
                     + np.array(v_com + v_com_prev + v_ref + feet_rel + z_off)
                     @ pq[p_size:].reshape(n_z, _COLUMNS))
        elif quadratic:
            prediction = models.predict_actions(
                np.array(v_com + v_com_prev + v_ref + v_ref + feet_rel), commands)
            table = (prediction @ np.dot(coefficients, t_maps).reshape(8, _COLUMNS)
                     + np.array(z_off) @ q_off + action_column)
        else:
            pred = models.predict(np.array(v_com), np.array(v_com_prev), commands,
                                  np.array(v_ref), np.array(feet_rel))
            prediction = np.concatenate([
                np.asarray(pred.com_displacement_B, float).reshape(n_actions, 3),
                np.asarray(pred.foot_displacement_B, float).reshape(n_actions, 2),
                np.asarray(pred.com_velocity_B, float).reshape(n_actions, 3)], axis=1)
            table = (prediction @ np.dot(coefficients, t_maps).reshape(8, _COLUMNS)
                     + np.array(z_off) @ q_off + action_column)
        if correct_terrain:
            table = _correct_for_terrain(table, costmap, raw, border_unusable, feet_h, swing,
                                         terrain_maps[swing], commands_vx_col, coefficients,
                                         t_terrain)
        # The swing pair's footholds: known, safe, clear of unsafe cells, no big jump.
        if raw is not None:
            clear, flat = _usable_at_cells(table[:, _GA:_GB + 2], raw, border_unusable)
            height = grid_height.take(flat) if track_heights else None
        else:
            clear, height = _usable_queried(costmap, table[:, _AX:_BX + 2], n_actions)
        needed = clearance
        if clearance_per_mps > 0.0:
            # More clearance where the command departs from the CoM's velocity: the models'
            # foothold error grows with the speed change (PlannerConfig).
            needed = (clearance + clearance_per_mps * np.abs(commands_vx - v_com[0]))[:, None]
        if check_height:
            # A foot whose old height is unknown may land anywhere (limit inf).
            both = (clear >= needed) & (np.abs(height - holds) <= limits)
        else:
            both = clear >= needed
        if step_up_margin > 0.0 or limit_level_changes:
            dh = height - (ha, hb)       # (M, 2) each swing foot's level change
        if step_up_margin > 0.0:
            # A foot that steps up must also be clear that far behind its foothold (along
            # the heading): stepping up, the robot lands short of the prediction. With
            # "both", only where the two swing feet step up together.
            up = dh > step_up_height
            if step_up_both:
                up &= up.all(axis=1, keepdims=True)
            if up.any():
                both &= ~up | (_usable_behind(table, costmap, raw, step_up_margin, c, s,
                                              border_unusable) >= clearance)
        ok = both[:, 0] & both[:, 1]
        if limit_level_changes:
            # Where a swing foot changes level, no big speed change: the models' foothold
            # error grows with both, and together lands feet on the edges (PlannerConfig).
            changes = (np.abs(dh) > step_up_height).any(axis=1)
            ok &= ~changes | (np.abs(commands_vx - v_com[0]) <= level_change_dv)
        if limit_from_rest and not any(v_ref):
            ok &= actions.from_rest
        if any_reverse and abs(v_com[0]) > reverse_speed:
            ok &= ~reverse
        # f = g + step cost + h, the step cost being
        # step_cost + w_foot * sum over the pair of max(0, d_max - d).
        if w_goal > 0:
            f_new = np.minimum(clear, d_max_m) @ foot_weights + (
                np.hypot(table[:, _GOAL], table[:, _GOAL + 1]) + (g + foot_cost_zero))
        else:
            f_new = np.minimum(clear, d_max_m) @ foot_weights + (g + foot_cost_zero)
        if any_steer:
            f_new += steer
        if w_heading > 0:
            f_new += heading_h(table[:, _GOAL], table[:, _GOAL + 1], table[:, _YAW])
        f_list, ok_list = f_new.tolist(), ok.tolist()
        rows = all_rows if all(ok_list) else [r for r in all_rows if ok_list[r]]
        if depth + 1 >= horizon:
            # The last level: a popped depth-N node ends the search, so only the cheapest
            # safe one can matter (no keys, no order).
            order = [min(rows, key=f_list.__getitem__)] if rows else []
            keys = None
        else:
            order = sorted(rows, key=f_list.__getitem__)
            keys = (table[:, _KEY:_KEY + 4].astype(np.int64) @ _KEY_WEIGHTS).tolist()
        if order:
            batch_id = len(batches)
            batches.append((table, clear, height, None, g, f_list, keys, order, node_id,
                            depth + 1, swing, node_key))
            f_best = f_list[order[0]]
            heapq.heappush(heap, (f_best, batch_id, 0))
            if depth + 1 > best[0] or (depth + 1 == best[0] and f_best < best[1]):
                best = (depth + 1, f_best, (batch_id, 0))

        # ---- pop the next node -----------------------------------------------------------
        node = None
        while heap:
            _, batch_id, rank = heapq.heappop(heap)
            batch = batches[batch_id]
            order = batch[7]
            if rank + 1 < len(order):
                heapq.heappush(heap, (batch[5][order[rank + 1]], batch_id, rank + 1))
            row = order[rank]
            keys = batch[6]
            key = keys[row] if keys is not None else None
            if key in closed:
                if key == batch[11]:
                    # Stepping in place: same cell and command as its parent, which could
                    # repeat this step up to the horizon. A terminal, like depth N.
                    status, result = "horizon", (batch_id, rank)
                    break
                continue
            values = batch[0][row].tolist()
            depth = batch[9]
            if _at_goal(-values[_GOAL] / goal_scale, -values[_GOAL + 1] / goal_scale,
                        values[_YAW], goal_tolerance_m, lateral_tolerance):
                status, result = "goal", (batch_id, rank)
                break
            if depth >= horizon:
                status, result = "horizon", (batch_id, rank)
                break
            closed.add(key)
            parent = nodes[batch[8]]
            moved_a, moved_b = DIAGONAL_FEET_LIST[batch[10]]
            feet = list(parent[3])
            feet[2 * moved_a], feet[2 * moved_a + 1] = values[_AX], values[_AX + 1]
            feet[2 * moved_b], feet[2 * moved_b + 1] = values[_BX], values[_BX + 1]
            feet_h = parent[4]
            if track_heights:
                feet_h = list(feet_h)
                feet_h[moved_a], feet_h[moved_b] = batch[2][row].tolist()
            # g = f - h (h is the norm of the pre-scaled goal columns).
            g_row = f_list_row = batch[5][row]
            if w_goal > 0:
                g_row = f_list_row - math.hypot(values[_GOAL], values[_GOAL + 1])
            if w_heading > 0:
                g_row -= float(heading_h(values[_GOAL], values[_GOAL + 1], values[_YAW]))
            node = (batch_id, row, g_row, feet, feet_h,
                    values[_V:_V + 3],
                    parent[5], commands_list[row], 1 - batch[10], depth,
                    values[_X], values[_Y], values[_YAW])
            node_id, node_key = len(nodes), key
            nodes.append(node)
            break
        if result is not None or node is None:
            break
        if time.perf_counter() > deadline:
            status = "time_budget"
            break

    if result is None:
        if best[2] is None:
            return _empty_plan("no_safe_step", expansions, t0)
        result = best[2]

    # Walk back from the result through the expanded parents.
    batch_id, rank = result
    row = batches[batch_id][7][rank]
    cost = batches[batch_id][5][row]
    chain = [(batch_id, row)]
    while batches[batch_id][8] != 0:
        batch_id, row = nodes[batches[batch_id][8]][:2]
        chain.append((batch_id, row))
    chain.reverse()
    values = np.array([batches[b][0][r] for b, r in chain])
    k = len(chain)
    step_costs = np.array([step_cost_of(batches[b][1][r], r) for b, r in chain])
    return Plan(commands=commands[[r for _, r in chain]],
                com_poses_W=values[:, _X:_YAW + 1],
                footholds_W=values[:, _AX:_BX + 2].reshape(k, 2, 2),
                swing_diagonals=np.array([batches[b][10] for b, _ in chain]),
                com_velocities_B=values[:, _V:_V + 3], step_costs=step_costs,
                first_step_cost=float(step_costs[0]), cost=float(cost), expansions=expansions,
                planning_time_ms=(time.perf_counter() - t0) * 1e3, status=status)
