"""Stance force distribution: the foot forces that best produce a desired trunk wrench.

    minimise  || W (A f - w_des) ||^2 + lambda ||f||^2
    with  A = [ I        ...  I       ]   (force rows)
              [ [r_1]x   ...  [r_n]x  ]   (moment rows about the CoM)

over the forces f_i (world frame) of the stance feet at r_i (from the CoM, world frame),
then each force is clipped into its friction cone (normal force at least f_min, tangential at
most mu * normal). The rotational rows are weighted well above the linear ones: with only a
diagonal pair down no moment can act about the line through the two feet, and asking for
linear force at the expense of attitude makes the trunk rock in roll.

With `bounded` (ControllerConfig.force_distribution_bounded) the normal-force floor is a
constraint of the least squares (an active set: feet that would fall below it are held at it
and the others solved again), as a QP force distribution on a real robot treats it. Solved
and then clipped, a foot that the unconstrained solution asks to pull is raised to the floor
while the others keep their share: on a step down, with the late swing foot's partner just
landed, the other two feet then push 1.6-1.8 times the robot's weight and throw the trunk up
(analysis/results/blind_stepdown.md).

With `friction_cone` (ControllerConfig.force_distribution_friction_cone, the default) the
friction cone is a constraint of the solve too. Each stance foot's force is its normal floor
plus a non-negative combination of the edges of a pyramid inscribed in the cone (FRICTION_EDGES
directions), and the weights are the non-negative least squares of the same objective
(Lawson and Hanson's active set, on the normal equations): every force is then inside the cone
and above the floor, and the wrench is the closest one those forces can make. Clipped
afterwards instead, a solution that leans on large tangential forces (three feet down, the
centre of mass beside their triangle: a late swing foot on a step down) keeps their direction
at a fraction of their size, and the moment they were to balance is gone: on tuning_7's stair
descent the clipped forces asked for +3.6 N m of roll made -59 N m, and the trunk rolled 45 deg
in 0.1 s.
"""

import numpy as np

from quadstep.controller.gait import jit
from quadstep.controller.swing import _maximum


# Edges of the friction pyramid: this many directions evenly around the cone (an inscribed
# octagon: at least cos(pi / 8) = 92 % of the cone's tangential reach in every direction).
FRICTION_EDGES = 8
# Weight of the edge coefficients' own regularisation (makes the normal equations definite).
_EDGE_REGULARISATION = 1e-8


def distribute_forces(r_feet_W, in_stance, wrench_W, rotational_weight, regularisation,
                      friction_coefficient, min_normal_force, bounded=False, friction_cone=False):
    """Foot forces (4, 3) in the world frame (zero for feet not in stance).

    Args:
        r_feet_W: (4, 3) foot positions relative to the CoM, world frame.
        in_stance: (4,) bools.
        wrench_W: (6,) desired force (3) then moment about the CoM (3), world frame.
        rotational_weight: weight of the moment rows (the force rows weigh 1).
        regularisation: lambda.
        friction_coefficient: mu of the friction cone (the forces are clipped into it, or
            with friction_cone solved inside its inscribed pyramid).
        min_normal_force: smallest normal (z) force of a stance foot.
        bounded: solve with that floor as a constraint rather than clip to it afterwards.
        friction_cone: solve with the floor and the friction cone (an inscribed pyramid) as
            constraints (overrides bounded); nothing is clipped afterwards.
    """
    return distribute_forces_kernel(
        np.ascontiguousarray(r_feet_W, dtype=float).reshape(4, 3),
        np.asarray(in_stance, dtype=np.bool_).reshape(4),
        np.ascontiguousarray(wrench_W, dtype=float).reshape(6), float(rotational_weight),
        float(regularisation), float(friction_coefficient), float(min_normal_force),
        bool(bounded), bool(friction_cone))


@jit
def distribute_forces_kernel(r_feet_W, in_stance, wrench_W, rotational_weight, regularisation,
                             friction_coefficient, min_normal_force, bounded, friction_cone):
    """distribute_forces on (4, 3), (4,) and (6,) arrays (compiled; the tick calls it)."""
    forces = np.zeros((4, 3))
    legs = np.flatnonzero(in_stance)
    n = len(legs)
    if n == 0:
        return forces
    if friction_cone:
        return _cone_forces(r_feet_W, legs, wrench_W, rotational_weight, regularisation,
                            friction_coefficient, min_normal_force)
    r = r_feet_W[legs]
    # A = [I ... I; [r_1]x ... [r_n]x], built in one go: (6, n, 3) then (6, 3n).
    A = np.zeros((6, n, 3))
    for i in range(n):
        A[0, i, 0] = A[1, i, 1] = A[2, i, 2] = 1.0
        A[3, i, 1], A[3, i, 2] = -r[i, 2], r[i, 1]
        A[4, i, 0], A[4, i, 2] = r[i, 2], -r[i, 0]
        A[5, i, 0], A[5, i, 1] = -r[i, 1], r[i, 0]
    A = A.reshape(6, 3 * n)
    weights = np.array([1.0, 1.0, 1.0, rotational_weight, rotational_weight, rotational_weight])
    Aw = A * weights.reshape(6, 1)
    H = Aw.T @ Aw
    for i in range(3 * n):
        H[i, i] += regularisation
    g = Aw.T @ (weights * wrench_W)
    if bounded:
        f = _solve_with_normal_bound(H, g, n, min_normal_force)
    else:
        f = np.linalg.solve(H, g).reshape(n, 3)
    # Friction cone (a pyramid would do too): clip normal, then scale the tangential part.
    for i in range(n):
        fz = _maximum(f[i, 2], min_normal_force)
        tangential = np.hypot(f[i, 0], f[i, 1])
        limit = friction_coefficient * fz
        scale = limit / _maximum(tangential, 1e-12) if tangential > limit else 1.0
        forces[legs[i], 0] = f[i, 0] * scale
        forces[legs[i], 1] = f[i, 1] * scale
        forces[legs[i], 2] = fz
    return forces


@jit
def _solve_with_normal_bound(H, g, n, min_normal_force):
    """min 1/2 f'Hf - g'f subject to f_z >= min_normal_force per foot (active set, (n, 3)).

    A foot whose normal force would fall below the bound is held at it and the others are
    solved again, until no free foot violates it: the bounded least squares that a QP
    force distribution solves, rather than the unconstrained solution clipped afterwards
    (which keeps the other feet's share and so pushes the trunk up).
    """
    x = np.linalg.solve(H, g)
    fixed = np.zeros(3 * n, dtype=np.bool_)
    for _ in range(n + 1):
        # The worst free violator (the lowest normal force below the floor), if any.
        worst, lowest = -1, np.inf
        for i in range(n):
            z = x[3 * i + 2]
            if z < min_normal_force - 1e-9 and not fixed[3 * i + 2] and z < lowest:
                worst, lowest = i, z
        if worst < 0 or _ == n:
            break
        # Hold it at the floor (one at a time keeps the set small) and solve the others.
        fixed[3 * worst + 2] = True
        free = np.flatnonzero(~fixed)
        held = np.flatnonzero(fixed)
        x[held] = min_normal_force
        H_free_held = np.empty((len(free), len(held)))
        H_free_free = np.empty((len(free), len(free)))
        for a in range(len(free)):
            for b in range(len(held)):
                H_free_held[a, b] = H[free[a], held[b]]
            for b in range(len(free)):
                H_free_free[a, b] = H[free[a], free[b]]
        rhs = g[free] - H_free_held @ x[held]
        x[free] = np.linalg.solve(H_free_free, rhs)
    return x.reshape(n, 3)


@jit
def _cone_forces(r_feet_W, legs, wrench_W, rotational_weight, regularisation,
                 friction_coefficient, min_normal_force):
    """distribute_forces with the floor and the friction pyramid as constraints (legs: the
    stance feet).

    f_i = f_min z + E c_i, c_i >= 0, E (3, K) the pyramid's edges (mu cos t, mu sin t, 1);
    minimise || W (A f - w) ||^2 + lambda ||f||^2 + eps ||c||^2 over c >= 0 (an NNLS).
    """
    n = len(legs)
    K = FRICTION_EDGES
    m = K * n
    E = np.empty((3, K))
    for j in range(K):
        angle = 2.0 * np.pi * j / K
        E[0, j] = friction_coefficient * np.cos(angle)
        E[1, j] = friction_coefficient * np.sin(angle)
        E[2, j] = 1.0
    weights = np.array([1.0, 1.0, 1.0, rotational_weight, rotational_weight, rotational_weight])
    # The weighted wrench map of the edge coefficients, (6, m), and what the floors make.
    AE = np.zeros((6, m))
    floor_wrench = np.zeros(6)
    for i in range(n):
        rx, ry, rz = r_feet_W[legs[i], 0], r_feet_W[legs[i], 1], r_feet_W[legs[i], 2]
        for j in range(K):
            ex, ey, ez = E[0, j], E[1, j], E[2, j]
            col = K * i + j
            AE[0, col], AE[1, col], AE[2, col] = ex, ey, ez
            AE[3, col] = ry * ez - rz * ey
            AE[4, col] = rz * ex - rx * ez
            AE[5, col] = rx * ey - ry * ex
        floor_wrench[2] += min_normal_force
        floor_wrench[3] += ry * min_normal_force
        floor_wrench[4] -= rx * min_normal_force
    residual = np.empty(6)
    for k in range(6):
        AE[k] *= weights[k]
        residual[k] = weights[k] * (wrench_W[k] - floor_wrench[k])
    # Normal equations: G = AE' AE + lambda E'E (per foot) + eps I, h = AE' r - lambda E' f0.
    G = AE.T @ AE
    h = AE.T @ residual
    EtE = E.T @ E
    for i in range(n):
        for a in range(K):
            h[K * i + a] -= regularisation * min_normal_force * E[2, a]
            for b in range(K):
                G[K * i + a, K * i + b] += regularisation * EtE[a, b]
    for a in range(m):
        G[a, a] += _EDGE_REGULARISATION
    c = _nnls_normal(G, h)
    forces = np.zeros((4, 3))
    for i in range(n):
        forces[legs[i], 2] = min_normal_force
        for j in range(K):
            for k in range(3):
                forces[legs[i], k] += E[k, j] * c[K * i + j]
    return forces


@jit
def _nnls_normal(G, h):
    """argmin 1/2 x'Gx - h'x over x >= 0, G positive definite: Lawson and Hanson's active set
    on the normal equations (the passive set grows by the most promising coefficient; a step
    that would make one negative stops at the boundary and drops it)."""
    m = len(h)
    x = np.zeros(m)
    passive = np.zeros(m, dtype=np.bool_)
    scale = 0.0
    for a in range(m):
        scale = _maximum(scale, abs(h[a]))
    tolerance = 1e-10 * (1.0 + scale)
    for _ in range(3 * m):
        gradient = h - G @ x
        best, best_value = -1, tolerance
        for a in range(m):
            if not passive[a] and gradient[a] > best_value:
                best, best_value = a, gradient[a]
        if best < 0:
            break
        passive[best] = True
        for _inner in range(3 * m):
            s = _passive_solve(G, h, passive)
            alpha, blocked = 1.0, False
            for a in range(m):
                if passive[a] and s[a] <= 0.0:
                    step = x[a] / (x[a] - s[a])
                    if step < alpha:
                        alpha = step
                    blocked = True
            if not blocked:
                x = s
                break
            for a in range(m):
                x[a] += alpha * (s[a] - x[a])
                if passive[a] and x[a] <= tolerance * 1e-6:
                    passive[a] = False
                    x[a] = 0.0
    return x


@jit
def _passive_solve(G, h, passive):
    """x with G[P, P] x[P] = h[P] on the passive set P, zero elsewhere."""
    index = np.flatnonzero(passive)
    k = len(index)
    sub = np.empty((k, k))
    rhs = np.empty(k)
    for a in range(k):
        rhs[a] = h[index[a]]
        for b in range(k):
            sub[a, b] = G[index[a], index[b]]
    solution = np.linalg.solve(sub, rhs)
    x = np.zeros(len(h))
    for a in range(k):
        x[index[a]] = solution[a]
    return x
