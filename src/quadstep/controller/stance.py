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
    forces = np.zeros((4, 3))
    legs = np.flatnonzero(in_stance)
    n = len(legs)
    if n == 0:
        return forces
    r = np.asarray(r_feet_W, dtype=float)[legs]
    # A = [I ... I; [r_1]x ... [r_n]x], built in one go: (6, n, 3) then (6, 3n).
    A = np.zeros((6, n, 3))
    A[0, :, 0] = A[1, :, 1] = A[2, :, 2] = 1.0
    A[3, :, 1], A[3, :, 2] = -r[:, 2], r[:, 1]
    A[4, :, 0], A[4, :, 2] = r[:, 2], -r[:, 0]
    A[5, :, 0], A[5, :, 1] = -r[:, 1], r[:, 0]
    A = A.reshape(6, 3 * n)
    weights = np.array([1.0, 1.0, 1.0, rotational_weight, rotational_weight, rotational_weight])
    Aw = A * weights[:, None]
    H = Aw.T @ Aw
    H.flat[::3 * n + 1] += regularisation
    g = Aw.T @ (weights * np.asarray(wrench_W, dtype=float))
    if bounded:
        f = _solve_with_normal_bound(H, g, n, min_normal_force)
    else:
        f = np.linalg.solve(H, g).reshape(n, 3)
    # Friction cone (a pyramid would do too): clip normal, then scale the tangential part.
    fz = np.maximum(f[:, 2], min_normal_force)
    tangential = np.hypot(f[:, 0], f[:, 1])
    limit = friction_coefficient * fz
    scale = np.where(tangential > limit, limit / np.maximum(tangential, 1e-12), 1.0)
    f[:, 0] *= scale
    f[:, 1] *= scale
    f[:, 2] = fz
    forces[legs] = f
    return forces


def _solve_with_normal_bound(H, g, n, min_normal_force):
    """min 1/2 f'Hf - g'f subject to f_z >= min_normal_force per foot (active set, (n, 3)).

    A foot whose normal force would fall below the bound is held at it and the others are
    solved again, until no free foot violates it: the bounded least squares that a QP
    force distribution solves, rather than the unconstrained solution clipped afterwards
    (which keeps the other feet's share and so pushes the trunk up).
    """
    # The first pass has no foot held: that is the unconstrained solution (the general
    # step below would give the same numbers, as g - H[:, []] @ [] = g; taken apart because
    # most ticks end here).
    x = np.linalg.solve(H, g)
    z = x[2::3]
    violating = z < min_normal_force - 1e-9
    if not violating.any():
        return x.reshape(n, 3)
    fixed = np.zeros(3 * n, dtype=bool)
    for _ in range(n):
        # Hold the worst violator at the floor (one at a time keeps the set small).
        worst = int(np.argmin(np.where(violating, z, np.inf)))
        fixed[3 * worst + 2] = True
        free = ~fixed
        x[fixed] = min_normal_force
        rhs = g[free] - H[np.ix_(free, fixed)] @ x[fixed]
        x[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        z = x[2::3]
        violating = (z < min_normal_force - 1e-9) & ~fixed[2::3]
        if not violating.any():
            break
    return x.reshape(n, 3)
