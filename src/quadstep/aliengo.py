"""Unitree Aliengo: names, the stand pose and the leg kinematics of our model (numpy only).

The model is models/aliengo/aliengo.sdf (figures: models/aliengo/README.md).
Leg order everywhere in quadstep: FL, FR, RL, RR (not the Unitree SDK's FR, FL, RR, RL).
Joints are leg-major: 3 * leg + {0 abad (hip), 1 thigh, 2 calf}.

Leg kinematics are in the trunk frame B (x forward, y left, z up). With q = (abad, thigh,
calf) and the hip (abad) joint at p_BH:

    p_HF = Rx(abad) [ -l1 sin(thigh) - l2 sin(thigh + calf),  d,
                      -l1 cos(thigh) - l2 cos(thigh + calf) ]

where d = +-0.0868 m is the lateral thigh offset (+ on left legs) and l1 = l2 = 0.25 m.
The functions take leading (4,) arrays for the four legs so that a controller tick is a few
vectorised operations.
"""

import math

import numpy as np

from quadstep import resource_path

LEG_NAMES = ("FL", "FR", "RL", "RR")
JOINT_NAMES = tuple(f"{leg}_{part}_joint" for leg in LEG_NAMES for part in ("hip", "thigh", "calf"))
BODY_NAMES = ("trunk",) + tuple(f"{leg}_{part}" for leg in LEG_NAMES
                                for part in ("hip", "thigh", "calf"))
FOOT_FRAME_NAMES = tuple(f"{leg}_foot" for leg in LEG_NAMES)
CALF_BODY_NAMES = tuple(f"{leg}_calf" for leg in LEG_NAMES)
MODEL_NAME = "aliengo"
MODEL_PATH = resource_path("models", "aliengo", "aliengo.sdf")
# package.xml in models/aliengo/ names the package `quadstep`.
MODEL_URL = "package://quadstep/aliengo.sdf"
PACKAGE_XML_PATH = resource_path("models", "aliengo", "package.xml")

# Geometry (aliengo.md "Geometry").
FRONT_HIND = np.array([1.0, 1.0, -1.0, -1.0])   # +1 front legs
MIRROR = np.array([1.0, -1.0, 1.0, -1.0])       # +1 left legs
HIP_OFFSETS_B = np.stack([0.2407 * FRONT_HIND, 0.051 * MIRROR, np.zeros(4)], axis=1)  # (4, 3)
THIGH_OFFSET_M = 0.0868
THIGH_LENGTH_M = 0.25
CALF_LENGTH_M = 0.25
FOOT_RADIUS_M = 0.0265
TOTAL_MASS_KG = 23.24   # trunk 11.644 + 4 x (hip 1.993 + thigh 0.639 + calf 0.207 + foot 0.06)

# Limits (models/aliengo/README.md, "Joints"), per joint in JOINT_NAMES order.
_LOWER = np.array([-1.2217, -0.524, -2.7751])
_UPPER = np.array([1.2217, 3.927, -0.6458])
JOINT_LOWER_LIMITS = np.tile(_LOWER, 4)
JOINT_UPPER_LIMITS = np.tile(_UPPER, 4)
JOINT_VELOCITY_LIMITS = np.tile([20.0, 20.0, 15.89], 4)
JOINT_EFFORT_LIMITS = np.tile([35.278, 35.278, 44.4], 4)

# Stand pose: thigh pi/4, calf -pi/2 puts each foot straight under its thigh joint, so the
# trunk's origin is 2 * 0.25 * cos(pi/4) + 0.0265 = 0.380 m above flat ground.
STAND_LEG_ANGLES = np.array([0.0, np.pi / 4, -np.pi / 2])
STAND_JOINT_ANGLES = np.tile(STAND_LEG_ANGLES, 4)
STAND_TRUNK_HEIGHT_M = float(2 * 0.25 * np.cos(np.pi / 4) + FOOT_RADIUS_M)


def _thigh_offsets():
    return THIGH_OFFSET_M * MIRROR


def leg_forward_kinematics(q_legs: np.ndarray) -> np.ndarray:
    """Foot-sphere centres in the trunk frame, p_BF (4, 3), from joint angles (4, 3)."""
    q = np.asarray(q_legs, dtype=float).reshape(4, 3)
    s0, c0 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s1, c1 = np.sin(q[:, 1]), np.cos(q[:, 1])
    s12, c12 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    x = -THIGH_LENGTH_M * s1 - CALF_LENGTH_M * s12
    y = _thigh_offsets()
    z = -THIGH_LENGTH_M * c1 - CALF_LENGTH_M * c12
    out = np.empty((4, 3))
    out[:, 0] = x + HIP_OFFSETS_B[:, 0]
    out[:, 1] = c0 * y - s0 * z + HIP_OFFSETS_B[:, 1]
    out[:, 2] = s0 * y + c0 * z + HIP_OFFSETS_B[:, 2]
    return out


def leg_jacobians(q_legs: np.ndarray) -> np.ndarray:
    """d p_BF / d q for each leg: (4, 3, 3), rows x, y, z; columns abad, thigh, calf."""
    q = np.asarray(q_legs, dtype=float).reshape(4, 3)
    s0, c0 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s1, c1 = np.sin(q[:, 1]), np.cos(q[:, 1])
    s12, c12 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    l1, l2 = THIGH_LENGTH_M, CALF_LENGTH_M
    y = _thigh_offsets()
    z = -l1 * c1 - l2 * c12
    dx1 = -l1 * c1 - l2 * c12
    dx2 = -l2 * c12
    dz1 = l1 * s1 + l2 * s12
    dz2 = l2 * s12
    J = np.empty((4, 3, 3))
    J[:, 0, 0] = 0.0
    J[:, 0, 1] = dx1
    J[:, 0, 2] = dx2
    J[:, 1, 0] = -s0 * y - c0 * z
    J[:, 1, 1] = -s0 * dz1
    J[:, 1, 2] = -s0 * dz2
    J[:, 2, 0] = c0 * y - s0 * z
    J[:, 2, 1] = c0 * dz1
    J[:, 2, 2] = c0 * dz2
    return J


_HIP_X = tuple(float(v) for v in HIP_OFFSETS_B[:, 0])
_HIP_Y = tuple(float(v) for v in HIP_OFFSETS_B[:, 1])
_THIGH_Y = tuple(float(v) for v in THIGH_OFFSET_M * MIRROR)


def leg_kinematics(q_legs: np.ndarray):
    """(p_BF (4, 3), Jacobians (4, 3, 3)) at once: the controller's per-tick call.

    Written with scalar math: for four 3-link legs that is several times faster than numpy
    on tiny arrays (the tests check it against leg_forward_kinematics and leg_jacobians).
    """
    q = np.asarray(q_legs, dtype=float).reshape(12).tolist()
    sin, cos = math.sin, math.cos
    l1, l2 = THIGH_LENGTH_M, CALF_LENGTH_M
    p = [0.0] * 12
    J = [0.0] * 36
    for i in range(4):
        abad, thigh, calf = q[3 * i], q[3 * i + 1], q[3 * i + 2]
        s0, c0 = sin(abad), cos(abad)
        s1, c1 = sin(thigh), cos(thigh)
        s12, c12 = sin(thigh + calf), cos(thigh + calf)
        y = _THIGH_Y[i]
        z = -l1 * c1 - l2 * c12
        py = c0 * y - s0 * z
        pz = s0 * y + c0 * z
        p[3 * i] = -l1 * s1 - l2 * s12 + _HIP_X[i]
        p[3 * i + 1] = py + _HIP_Y[i]
        p[3 * i + 2] = pz
        dz2 = l2 * s12
        dz1 = l1 * s1 + dz2
        J[9 * i:9 * i + 9] = (0.0, z, -l2 * c12, -pz, -s0 * dz1, -s0 * dz2, py, c0 * dz1,
                              c0 * dz2)
    return np.array(p).reshape(4, 3), np.array(J).reshape(4, 3, 3)


def leg_inverse_kinematics(p_BF: np.ndarray, legs=None) -> np.ndarray:
    """Joint angles (n, 3) that put each foot at p_BF (n, 3), knees bent backward (calf < 0).

    Args:
        p_BF: (4, 3) foot targets in the trunk frame, or (n, 3) for the legs `legs`.
        legs: indices (n,) of the legs in p_BF; None means all four in order.

    Targets out of reach are pulled onto the reachable shell, so the result is always finite.
    """
    legs = list(range(4)) if legs is None else [int(k) for k in np.asarray(legs).reshape(-1)]
    targets = np.asarray(p_BF, dtype=float).reshape(-1, 3).tolist()
    l1, l2 = THIGH_LENGTH_M, CALF_LENGTH_M
    max_reach = (l1 + l2) * 0.999
    out = []
    for leg, (x, y, z) in zip(legs, targets):
        x -= _HIP_X[leg]
        y -= _HIP_Y[leg]
        d = _THIGH_Y[leg]
        z_leg = -math.sqrt(max(y * y + z * z - d * d, 1e-6))
        abad = math.atan2(z, y) - math.atan2(z_leg, d)
        abad = (abad + math.pi) % (2 * math.pi) - math.pi
        reach = math.sqrt(max(x * x + z_leg * z_leg, 1e-12))
        if reach > max_reach:
            x *= max_reach / reach
            z_leg *= max_reach / reach
        cos_knee = (x * x + z_leg * z_leg - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        calf = -math.acos(min(max(cos_knee, -1.0), 1.0))
        thigh = math.atan2(-x, -z_leg) - math.atan2(l2 * math.sin(calf), l1 + l2 * math.cos(calf))
        out.append((abad, thigh, calf))
    return np.array(out).reshape(-1, 3)


STAND_FEET_B = leg_forward_kinematics(STAND_JOINT_ANGLES)   # (4, 3)
