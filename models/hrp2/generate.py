#!/usr/bin/env python3
"""Writes hrp2.urdf, the project's HRP-2-class humanoid, from the parameter table below.

Standard library only. Every link is a box-shaped rigid body: its inertia tensor is the
solid-box tensor of its collision box scaled to the link mass, so each tensor is positive
definite and satisfies the triangle inequality by construction. Sources and estimates are
listed in README.md beside this file. Run: python3 models/hrp2/generate.py
"""
import math
import pathlib

# name, parent link, joint name, joint type, axis, joint origin xyz (in parent link frame),
# mass kg, box size (x, y, z) m, box centre in link frame, limits (lower, upper, effort, velocity)
D2R = math.pi / 180.0

def leg(side):
    s = -1.0 if side == "R" else 1.0
    p = side + "LEG"
    lo = lambda a, b: (a * D2R, b * D2R)
    # Hip yaw/roll ranges are mirrored left/right.
    yaw = lo(-45, 30) if side == "R" else lo(-30, 45)
    roll = lo(-35, 17) if side == "R" else lo(-17, 35)
    aroll = lo(-20, 35) if side == "R" else lo(-35, 20)
    return [
        (p + "_LINK0", "BODY", p + "_JOINT0", "revolute", (0, 0, 1), (0.0, 0.06 * s, 0.0),
         1.2, (0.10, 0.08, 0.06), (0.0, 0.0, -0.03), (*yaw, 80.0, 4.0)),
        (p + "_LINK1", p + "_LINK0", p + "_JOINT1", "revolute", (1, 0, 0), (0.0, 0.0, -0.07),
         1.1, (0.10, 0.08, 0.08), (0.0, 0.0, 0.0), (*roll, 160.0, 4.0)),
        (p + "_LINK2", p + "_LINK1", p + "_JOINT2", "revolute", (0, 1, 0), (0.0, 0.0, 0.0),
         3.6, (0.11, 0.10, 0.30), (0.0, 0.0, -0.15), (-125 * D2R, 42 * D2R, 200.0, 4.0)),
        (p + "_LINK3", p + "_LINK2", p + "_JOINT3", "revolute", (0, 1, 0), (0.0, 0.0, -0.30),
         2.4, (0.10, 0.09, 0.30), (0.0, 0.0, -0.15), (-1 * D2R, 150 * D2R, 300.0, 4.0)),
        (p + "_LINK4", p + "_LINK3", p + "_JOINT4", "revolute", (0, 1, 0), (0.0, 0.0, -0.30),
         0.7, (0.08, 0.08, 0.06), (0.0, 0.0, 0.0), (-75 * D2R, 42 * D2R, 160.0, 4.0)),
        (p + "_LINK5", p + "_LINK4", p + "_JOINT5", "revolute", (1, 0, 0), (0.0, 0.0, 0.0),
         1.2, (0.24, 0.136, 0.035), (0.015, 0.0, -0.0875), (*aroll, 100.0, 4.0)),
    ]

def arm(side):
    s = -1.0 if side == "R" else 1.0
    p = side + "ARM"
    lo = lambda a, b: (a * D2R, b * D2R)
    sroll = lo(-95, 10) if side == "R" else lo(-10, 95)
    syaw = lo(-90, 90)
    wyaw = lo(-90, 90)
    return [
        (p + "_LINK0", "CHEST_LINK1", p + "_JOINT0", "revolute", (0, 1, 0), (0.008, 0.25 * s, 0.181),
         1.0, (0.08, 0.08, 0.08), (0.0, 0.0, 0.0), (-180 * D2R, 60 * D2R, 60.0, 4.0)),
        (p + "_LINK1", p + "_LINK0", p + "_JOINT1", "revolute", (1, 0, 0), (0.0, 0.0, 0.0),
         0.8, (0.07, 0.07, 0.07), (0.0, 0.0, 0.0), (*sroll, 60.0, 4.0)),
        (p + "_LINK2", p + "_LINK1", p + "_JOINT2", "revolute", (0, 0, 1), (0.0, 0.0, 0.0),
         1.3, (0.08, 0.08, 0.25), (0.0, 0.0, -0.125), (*syaw, 40.0, 4.0)),
        (p + "_LINK3", p + "_LINK2", p + "_JOINT3", "revolute", (0, 1, 0), (0.0, 0.0, -0.25),
         0.9, (0.07, 0.07, 0.07), (0.0, 0.0, 0.0), (-135 * D2R, 0.0, 40.0, 4.0)),
        (p + "_LINK4", p + "_LINK3", p + "_JOINT4", "revolute", (0, 0, 1), (0.0, 0.0, 0.0),
         0.6, (0.06, 0.06, 0.25), (0.0, 0.0, -0.125), (*wyaw, 20.0, 4.0)),
        (p + "_LINK5", p + "_LINK4", p + "_JOINT5", "revolute", (0, 1, 0), (0.0, 0.0, -0.25),
         0.5, (0.06, 0.06, 0.06), (0.0, 0.0, 0.0), (-90 * D2R, 90 * D2R, 20.0, 4.0)),
        (p + "_LINK6", p + "_LINK5", p + "_JOINT6", "revolute", (1, 0, 0), (0.0, 0.0, -0.06),
         0.4, (0.06, 0.04, 0.10), (0.0, 0.0, -0.05), (-60 * D2R, 16 * D2R, 10.0, 4.0)),
    ]

LINKS = (
    leg("R") + leg("L") + [
        ("CHEST_LINK0", "BODY", "CHEST_JOINT0", "revolute", (0, 0, 1), (0.032, 0.0, 0.33),
         1.5, (0.12, 0.12, 0.08), (0.0, 0.0, 0.0), (-45 * D2R, 45 * D2R, 180.0, 4.0)),
        ("CHEST_LINK1", "CHEST_LINK0", "CHEST_JOINT1", "revolute", (0, 1, 0), (0.0, 0.0, 0.0),
         15.5, (0.25, 0.40, 0.34), (-0.02, 0.0, 0.14), (-5 * D2R, 60 * D2R, 180.0, 4.0)),
        ("HEAD_LINK0", "CHEST_LINK1", "HEAD_JOINT0", "revolute", (0, 0, 1), (-0.007, 0.0, 0.30),
         0.4, (0.06, 0.06, 0.06), (0.0, 0.0, 0.0), (-45 * D2R, 45 * D2R, 10.0, 4.0)),
        ("HEAD_LINK1", "HEAD_LINK0", "HEAD_JOINT1", "revolute", (0, 1, 0), (0.0, 0.0, 0.0),
         1.6, (0.18, 0.17, 0.14), (0.03, 0.0, 0.06), (-30 * D2R, 45 * D2R, 10.0, 4.0)),
    ] + arm("R") + arm("L")
)

WAIST = ("BODY", 7.6, (0.20, 0.26, 0.14), (0.0, 0.0, 0.02))

# Fixed operational frames: name, parent link, xyz, rpy.
SOLE_Z = -0.105
SOLE_X, SOLE_HX, SOLE_HY = 0.015, 0.12, 0.068
TILT = 30.0 * D2R  # stereo head tilt towards the ground
FRAMES = []
for side, link in (("r", "RLEG_LINK5"), ("l", "LLEG_LINK5")):
    FRAMES.append((side + "_sole", link, (SOLE_X, 0.0, SOLE_Z), (0, 0, 0)))
    corners = [(SOLE_HX, -SOLE_HY), (SOLE_HX, SOLE_HY), (-SOLE_HX, SOLE_HY), (-SOLE_HX, -SOLE_HY)]
    for k, (cx, cy) in enumerate(corners, start=1):
        FRAMES.append((f"{side}_sole_c{k}", side + "_sole", (cx, cy, 0.0), (0, 0, 0)))
FRAMES.append(("imu", "BODY", (0.0, 0.0, 0.07), (0, 0, 0)))
# Optical frames: z along the optical axis, x right, y down; pitched TILT below the horizon.
# rpy = (-pi/2 - TILT, 0, -pi/2) maps the optical axis to forward-and-down.
for side, y in (("left", 0.072), ("right", -0.072)):
    FRAMES.append((f"{side}_camera_optical", "HEAD_LINK1", (0.09, y, 0.07), (-math.pi / 2 - TILT, 0.0, -math.pi / 2)))

def box_inertia(m, size):
    x, y, z = size
    return (m * (y * y + z * z) / 12.0, m * (x * x + z * z) / 12.0, m * (x * x + y * y) / 12.0)

def f(v):
    return " ".join(f"{c:.6g}" for c in v)

def link_xml(name, mass, size, centre):
    ixx, iyy, izz = box_inertia(mass, size)
    return f"""  <link name="{name}">
    <inertial>
      <origin xyz="{f(centre)}" rpy="0 0 0"/>
      <mass value="{mass:.6g}"/>
      <inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/>
    </inertial>
    <visual>
      <origin xyz="{f(centre)}" rpy="0 0 0"/>
      <geometry><box size="{f(size)}"/></geometry>
      <material name="hrp2_grey"/>
    </visual>
    <collision>
      <origin xyz="{f(centre)}" rpy="0 0 0"/>
      <geometry><box size="{f(size)}"/></geometry>
    </collision>
  </link>
"""

def main():
    out = ['<?xml version="1.0"?>\n',
           '<!-- Generated by models/hrp2/generate.py: edit the table there, not this file. -->\n',
           '<robot name="hrp2">\n',
           '  <material name="hrp2_grey"><color rgba="0.75 0.77 0.80 1"/></material>\n']
    out.append(link_xml(*WAIST))
    for (name, parent, jname, jtype, axis, xyz, mass, size, centre, lim) in LINKS:
        out.append(link_xml(name, mass, size, centre))
        lower, upper, effort, vel = lim
        out.append(f"""  <joint name="{jname}" type="{jtype}">
    <parent link="{parent}"/>
    <child link="{name}"/>
    <origin xyz="{f(xyz)}" rpy="0 0 0"/>
    <axis xyz="{f(axis)}"/>
    <limit lower="{lower:.6g}" upper="{upper:.6g}" effort="{effort:.6g}" velocity="{vel:.6g}"/>
  </joint>
""")
    for (name, parent, xyz, rpy) in FRAMES:
        out.append(f"""  <link name="{name}"/>
  <joint name="{name}_joint" type="fixed">
    <parent link="{parent}"/>
    <child link="{name}"/>
    <origin xyz="{f(xyz)}" rpy="{f(rpy)}"/>
  </joint>
""")
    out.append("</robot>\n")
    here = pathlib.Path(__file__).resolve().parent
    (here / "hrp2.urdf").write_text("".join(out))
    total = WAIST[1] + sum(l[6] for l in LINKS)
    print(f"wrote {here / 'hrp2.urdf'}: {len(LINKS)} actuated joints, total mass {total:.2f} kg")

if __name__ == "__main__":
    main()
