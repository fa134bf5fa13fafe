"""Writes aliengo.sdf from the figures of Unitree's Aliengo description (README.md says where each comes from).

Run from the repository root:  .venv/bin/python models/aliengo/make_sdf.py
The SDFormat file is committed; this script is how it was written, so that every
number in it can be traced to one line below.
"""

import os

import numpy as np

# ---- figures (README.md, "The figures and where they come from") ------------------------
HIP_IN_TRUNK = (0.2407, 0.051, 0.0)
THIGH_IN_HIP_Y = 0.0868
THIGH_LENGTH = 0.25
CALF_LENGTH = 0.25
FOOT_RADIUS = 0.0265
FOOT_MASS = 0.06
FOOT_I = 1.6854e-5

TRUNK_BOX = (0.647, 0.150, 0.112)
HIP_CYLINDER = dict(radius=0.046, length=0.0418, y=0.083)
THIGH_BOX = (0.0374, 0.043, 0.25)
CALF_BOX = (0.0208, 0.016, 0.25)

# (mass, com, ixx, ixy, ixz, iyy, iyz, izz), left-front values.
TRUNK = (11.644, (0.008811, 0.003839, 0.000273),
         0.051944892, 0.001703617, 0.000235941, 0.24693924, 0.000119783, 0.270948307)
HIP = (1.993, (-0.022191, 0.015144, -0.000015),
       0.002446735, -0.00059805, 1.945e-6, 0.003925876, 1.284e-6, 0.004148145)
THIGH = (0.639, (-0.005607, -0.003877, -0.048199),
         0.004173855, 1.0284e-5, -0.000318874, 0.004343802, 0.000109233, 0.000340136)
CALF = (0.207, (0.002781, 0.000063, -0.142518),
        0.002129279, 3.9e-8, 5.757e-6, 0.002141463, -5.16e-7, 3.7583e-5)

# name: (axis, lower, upper, velocity, effort)
JOINTS = {
    "hip": ((1, 0, 0), -1.2217, 1.2217, 20.0, 35.278),
    "thigh": ((0, 1, 0), -0.524, 3.927, 20.0, 35.278),
    "calf": ((0, 1, 0), -2.7751, -0.6458, 15.89, 44.4),
}

LEGS = {  # name: (front_hind, mirror)
    "FL": (+1, +1), "FR": (+1, -1), "RL": (-1, +1), "RR": (-1, -1)}


def inertia_matrix(ixx, ixy, ixz, iyy, iyz, izz):
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def lump(m1, c1, I1, m2, c2, I2):
    """Mass, COM and inertia about the COM of two rigid parts (parallel-axis theorem)."""
    m = m1 + m2
    c1, c2 = np.asarray(c1, float), np.asarray(c2, float)
    c = (m1 * c1 + m2 * c2) / m

    def shift(mass, ci):
        d = ci - c
        return mass * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, I1 + shift(m1, c1) + I2 + shift(m2, c2)


def fmt(values):
    return " ".join(f"{v:.9g}" for v in values)


def inertial_xml(mass, com, inertia, indent):
    pad = " " * indent
    return (f"{pad}<inertial>\n"
            f"{pad}  <pose>{fmt(com)} 0 0 0</pose>\n"
            f"{pad}  <mass>{mass:.9g}</mass>\n"
            f"{pad}  <inertia>\n"
            f"{pad}    <ixx>{inertia[0, 0]:.9g}</ixx><ixy>{inertia[0, 1]:.9g}</ixy>"
            f"<ixz>{inertia[0, 2]:.9g}</ixz>\n"
            f"{pad}    <iyy>{inertia[1, 1]:.9g}</iyy><iyz>{inertia[1, 2]:.9g}</iyz>"
            f"<izz>{inertia[2, 2]:.9g}</izz>\n"
            f"{pad}  </inertia>\n"
            f"{pad}</inertial>\n")


def shape_xml(name, pose, geometry, color, indent, collision=True, visual=True):
    pad = " " * indent
    out = ""
    kinds = (("collision", ""), ("visual", f"{pad}  <material><diffuse>{color}</diffuse></material>\n"))
    for kind, extra in kinds:
        if (kind == "collision" and not collision) or (kind == "visual" and not visual):
            continue
        out += (f"{pad}<{kind} name=\"{name}_{kind}\">\n"
                f"{pad}  <pose>{pose}</pose>\n"
                f"{pad}  <geometry>{geometry}</geometry>\n{extra}"
                f"{pad}</{kind}>\n")
    return out


def box(size):
    return f"<box><size>{fmt(size)}</size></box>"


def link_xml(name, pose, mass, com, inertia, shapes):
    return (f"    <link name=\"{name}\">\n"
            f"      <pose relative_to=\"{pose[0]}\">{fmt(pose[1])} 0 0 0</pose>\n"
            + inertial_xml(mass, com, inertia, 6) + shapes +
            "    </link>\n")


def joint_xml(name, parent, child, kind):
    axis, lower, upper, velocity, effort = JOINTS[kind]
    return (f"    <joint name=\"{name}\" type=\"revolute\">\n"
            f"      <parent>{parent}</parent>\n"
            f"      <child>{child}</child>\n"
            f"      <axis>\n"
            f"        <xyz>{fmt(axis)}</xyz>\n"
            f"        <limit><lower>{lower}</lower><upper>{upper}</upper>"
            f"<velocity>{velocity}</velocity><effort>{effort}</effort></limit>\n"
            f"        <dynamics><damping>0</damping><friction>0</friction></dynamics>\n"
            f"      </axis>\n"
            f"    </joint>\n")


def leg_xml(leg, front_hind, mirror):
    out = ""
    # Hip (abad) link.
    m, c, *i = HIP
    com = (c[0] * front_hind, c[1] * mirror, c[2])
    ixx, ixy, ixz, iyy, iyz, izz = i
    inertia = inertia_matrix(ixx, ixy * mirror * front_hind, ixz * front_hind, iyy, iyz * mirror, izz)
    hip_pose = (HIP_IN_TRUNK[0] * front_hind, HIP_IN_TRUNK[1] * mirror, HIP_IN_TRUNK[2])
    shapes = shape_xml(f"{leg}_hip", f"0 {HIP_CYLINDER['y'] * mirror:.9g} 0 1.5707963267949 0 0",
                       f"<cylinder><radius>{HIP_CYLINDER['radius']}</radius>"
                       f"<length>{HIP_CYLINDER['length']}</length></cylinder>",
                       "0.25 0.25 0.25 1", 6)
    out += link_xml(f"{leg}_hip", ("trunk", hip_pose), m, com, inertia, shapes)
    out += joint_xml(f"{leg}_hip_joint", "trunk", f"{leg}_hip", "hip")
    # Thigh link.
    m, c, *i = THIGH
    com = (c[0], c[1] * mirror, c[2])
    ixx, ixy, ixz, iyy, iyz, izz = i
    inertia = inertia_matrix(ixx, ixy * mirror, ixz, iyy, iyz * mirror, izz)
    shapes = shape_xml(f"{leg}_thigh", f"0 0 {-THIGH_LENGTH / 2} 0 0 0", box(THIGH_BOX),
                       "0.85 0.85 0.85 1", 6)
    out += link_xml(f"{leg}_thigh", (f"{leg}_hip", (0, THIGH_IN_HIP_Y * mirror, 0)),
                    m, com, inertia, shapes)
    out += joint_xml(f"{leg}_thigh_joint", f"{leg}_hip", f"{leg}_thigh", "thigh")
    # Calf link with the foot sphere lumped into it (one rigid body).
    m, c, *i = CALF
    m, com, inertia = lump(m, c, inertia_matrix(*i),
                           FOOT_MASS, (0, 0, -CALF_LENGTH), FOOT_I * np.eye(3))
    shapes = shape_xml(f"{leg}_calf", f"0 0 {-CALF_LENGTH / 2} 0 0 0", box(CALF_BOX),
                       "0.25 0.25 0.25 1", 6)
    shapes += shape_xml(f"{leg}_foot", f"0 0 {-CALF_LENGTH} 0 0 0",
                        f"<sphere><radius>{FOOT_RADIUS}</radius></sphere>", "0.1 0.1 0.1 1", 6)
    out += link_xml(f"{leg}_calf", (f"{leg}_thigh", (0, 0, -THIGH_LENGTH)), m, com, inertia, shapes)
    out += joint_xml(f"{leg}_calf_joint", f"{leg}_thigh", f"{leg}_calf", "calf")
    out += (f"    <frame name=\"{leg}_foot\" attached_to=\"{leg}_calf\">\n"
            f"      <pose relative_to=\"{leg}_calf\">0 0 {-CALF_LENGTH} 0 0 0</pose>\n"
            f"    </frame>\n")
    return out


def make_sdf() -> str:
    m, c, *i = TRUNK
    trunk = (
        "    <link name=\"trunk\">\n"
        "      <pose>0 0 0 0 0 0</pose>\n"
        + inertial_xml(m, c, inertia_matrix(*i), 6)
        # The trunk's box is its visual; its collision is the ellipsoid with the box's extents
        # (box-vs-terrain-box point contact made the whole plant step 75 % slower: README).
        + shape_xml("trunk", "0 0 0 0 0 0", box(TRUNK_BOX), "0.9 0.6 0.1 1", 6, collision=False)
        + shape_xml("trunk", "0 0 0 0 0 0",
                    f"<ellipsoid><radii>{fmt(np.array(TRUNK_BOX) / 2)}</radii></ellipsoid>",
                    "0.9 0.6 0.1 1", 6, visual=False) +
        "    </link>\n")
    legs = "".join(leg_xml(leg, *signs) for leg, signs in LEGS.items())
    links = ["trunk"] + [f"{leg}_{part}" for leg in LEGS for part in ("hip", "thigh", "calf")]
    members = "".join(f"      <drake:member>{name}</drake:member>\n" for name in links)
    return (
        "<?xml version=\"1.0\"?>\n"
        "<!-- Unitree Aliengo, written by quadstep from the figures of Unitree's description\n"
        "     by models/aliengo/make_sdf.py (models/aliengo/README.md says where each comes from).\n"
        "     Do not edit by hand: change make_sdf.py and run it again. -->\n"
        "<sdf version=\"1.9\" xmlns:drake=\"http://drake.mit.edu\">\n"
        "  <model name=\"aliengo\">\n"
        + trunk + legs +
        "    <!-- No self-collision: only the robot against the terrain. -->\n"
        "    <drake:collision_filter_group name=\"robot\">\n"
        + members +
        "      <drake:ignored_collision_filter_group>robot</drake:ignored_collision_filter_group>\n"
        "    </drake:collision_filter_group>\n"
        "  </model>\n"
        "</sdf>\n")


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, "aliengo.sdf"), "w") as f:
        f.write(make_sdf())
