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
"""

import numpy as np

from quadstep.controller.gait import jit
from quadstep.controller.swing import _maximum


def distribute_forces(r_feet_W, in_stance, wrench_W, rotational_weight, regularisation,
                      friction_coefficient, min_normal_force, bounded=False):
    """Foot forces (4, 3) in the world frame (zero for feet not in stance).

    Args:
        r_feet_W: (4, 3) foot positions relative to the CoM, world frame.
        in_stance: (4,) bools.
        wrench_W: (6,) desired force (3) then moment about the CoM (3), world frame.
        rotational_weight: weight of the moment rows (the force rows weigh 1).
        regularisation: lambda.
        friction_coefficient: mu of the cone the forces are clipped into.
        min_normal_force: smallest normal (z) force of a stance foot.
        bounded: solve with that floor as a constraint rather than clip to it afterwards.
    """
    return distribute_forces_kernel(
        np.ascontiguousarray(r_feet_W, dtype=float).reshape(4, 3),
        np.asarray(in_stance, dtype=np.bool_).reshape(4),
        np.ascontiguousarray(wrench_W, dtype=float).reshape(6), float(rotational_weight),
        float(regularisation), float(friction_coefficient), float(min_normal_force),
        bool(bounded))


@jit
def distribute_forces_kernel(r_feet_W, in_stance, wrench_W, rotational_weight, regularisation,
                             friction_coefficient, min_normal_force, bounded):
    """distribute_forces on (4, 3), (4,) and (6,) arrays (compiled; the tick calls it)."""
    forces = np.zeros((4, 3))
    legs = np.flatnonzero(in_stance)
    n = len(legs)
    if n == 0:
        return forces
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
