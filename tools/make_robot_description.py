#!/usr/bin/env python3
"""Write the project's Panda description (robot/*.urdf, robot/panda.json) from shared/reference.

The numbers come verbatim from reference/panda_parameters.json (kinematics, inertials, limits)
and reference/panda_spheres.json (VAMP's sphere model, emitted as URDF <collision> spheres).
The catcher (SPEC 1) is the project's own end effector; its inertial and spheres are derived
here and documented in docs/ROBOT.md. Run from the repository root:

    python3 tools/make_robot_description.py [path/to/shared/reference]
"""
import json
import sys
from pathlib import Path

REF = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared/reference")
OUT = Path("robot")

params = json.loads((REF / "panda_parameters.json").read_text())
spheres = json.loads((REF / "panda_spheres.json").read_text())

# Catcher (SPEC 1): cup of radius 0.10 m, mass 0.35 kg, opening centre 0.12 m along flange z.
CATCHER_OFFSET = 0.12
CATCHER_MASS = 0.35
CATCHER_RADIUS = 0.10
# Inertial: a solid cylinder r = 0.10 m, h = 0.12 m between flange and opening (an upper bound
# for a cup shell of that envelope), COM halfway, expressed in the catcher frame.
_h = CATCHER_OFFSET
CATCHER_INERTIAL = {
    "com_xyz": [0.0, 0.0, -_h / 2],
    "ixx": CATCHER_MASS * (3 * CATCHER_RADIUS**2 + _h**2) / 12,
    "iyy": CATCHER_MASS * (3 * CATCHER_RADIUS**2 + _h**2) / 12,
    "izz": CATCHER_MASS * CATCHER_RADIUS**2 / 2,
}
# Collision spheres in the catcher frame (origin = opening centre, z = opening normal):
# a stem at the flange, a bowl sphere, and a rim ring of 8 spheres whose outer envelope
# (0.08 + 0.025 = 0.105 m) covers the 0.10 m rim.
CATCHER_SPHERES = [
    {"center": [0.0, 0.0, -0.09], "radius": 0.04},
    {"center": [0.0, 0.0, -0.05], "radius": 0.06},
]
import math

for k in range(8):
    a = 2 * math.pi * k / 8
    CATCHER_SPHERES.append(
        {"center": [round(0.08 * math.cos(a), 12), round(0.08 * math.sin(a), 12), -0.02], "radius": 0.025}
    )


def fmt(v):
    return " ".join(repr(float(x)) for x in v)


def inertial_xml(mass, com, inertia):
    return (
        f'    <inertial>\n      <origin xyz="{fmt(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{float(mass)!r}"/>\n'
        f'      <inertia ixx="{inertia["ixx"]!r}" ixy="{inertia.get("ixy", 0.0)!r}" ixz="{inertia.get("ixz", 0.0)!r}" '
        f'iyy="{inertia["iyy"]!r}" iyz="{inertia.get("iyz", 0.0)!r}" izz="{inertia["izz"]!r}"/>\n    </inertial>\n'
    )


def collision_xml(sph):
    return "".join(
        f'    <collision>\n      <origin xyz="{fmt(s["center"])}" rpy="0 0 0"/>\n'
        f'      <geometry><sphere radius="{float(s["radius"])!r}"/></geometry>\n    </collision>\n'
        for s in sph
    )


def link_xml(name, inertial="", collision=""):
    return f'  <link name="{name}">\n{inertial}{collision}  </link>\n'


def joint_xml(name, jtype, parent, child, xyz, rpy, limit=None):
    s = f'  <joint name="{name}" type="{jtype}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    s += f'    <origin xyz="{fmt(xyz)}" rpy="{fmt(rpy)}"/>\n'
    if limit is not None:
        s += '    <axis xyz="0 0 1"/>\n'
        s += (
            f'    <limit lower="{limit["lower"]!r}" upper="{limit["upper"]!r}" '
            f'effort="{limit["effort_limit"]!r}" velocity="{limit["velocity_limit"]!r}"/>\n'
        )
    return s + "  </joint>\n"


links = {l["name"]: l for l in params["links"]}
sph = spheres["links"]
vamp_joints = {j["name"]: j for j in spheres["joints"]}


def arm():
    s = ""
    for name in [f"panda_link{i}" for i in range(9)]:
        l = links[name]
        s += link_xml(name, inertial_xml(l["mass"], l["com_xyz"], l["inertia"]), collision_xml(sph.get(name, [])))
    for j in params["joints"]:
        s += joint_xml(j["name"], "revolute", j["parent"], j["child"], j["origin_xyz"], j["origin_rpy"], j)
    f = params["flange"]
    s += joint_xml(f["name"], "fixed", f["parent"], f["child"], f["origin_xyz"], f["origin_rpy"])
    return s


def hand():
    h = params["franka_hand_optional"]
    hl = {l["name"]: l for l in h["links"]}
    m = h["mount"]
    s = link_xml("panda_hand", inertial_xml(hl["panda_hand"]["mass"], hl["panda_hand"]["com_xyz"], hl["panda_hand"]["inertia"]),
                 collision_xml(sph["panda_hand"]))
    s += joint_xml("panda_hand_joint", "fixed", m["parent"], m["child"], m["origin_xyz"], m["origin_rpy"])
    # Fingers are fixed where the sphere model fixes them (VAMP's joint table), so dynamics and
    # collision describe the same body.
    for finger, jn in (("panda_leftfinger", "panda_finger_joint1"), ("panda_rightfinger", "panda_finger_joint2")):
        l = hl[finger]
        s += link_xml(finger, inertial_xml(l["mass"], l["com_xyz"], l["inertia"]), collision_xml(sph[finger]))
        vj = vamp_joints[jn]
        s += joint_xml(jn, "fixed", "panda_hand", finger, vj["origin_xyz"], vj["origin_rpy"])
    t = h["tcp"]
    s += link_xml("panda_hand_tcp")
    s += joint_xml("panda_hand_tcp_joint", "fixed", t["parent"], t["child"], t["origin_xyz"], t["origin_rpy"])
    return s


def catcher():
    s = link_xml("panda_catcher", inertial_xml(CATCHER_MASS, CATCHER_INERTIAL["com_xyz"], CATCHER_INERTIAL),
                 collision_xml(CATCHER_SPHERES))
    s += joint_xml("panda_catcher_joint", "fixed", "panda_link8", "panda_catcher", [0, 0, CATCHER_OFFSET], [0, 0, 0])
    return s


HEADER = (
    '<?xml version="1.0"?>\n<!-- Generated by tools/make_robot_description.py from shared/reference '
    "(panda_parameters.json: Franka franka_description FER; panda_spheres.json: VAMP 0.6.4). "
    "Do not edit by hand. -->\n"
)
variants = {"none": "", "hand": hand(), "catcher": catcher()}
for name, extra in variants.items():
    text = HEADER + f'<robot name="panda_{name}">\n' + arm() + extra + "</robot>\n"
    (OUT / f"panda_{name}.urdf").write_text(text)

pairs = [list(p) for p in spheres["self_collision_pairs"]]
hand_links = ("panda_hand", "panda_leftfinger", "panda_rightfinger")
catcher_pairs = sorted({(a, "panda_catcher") for a, b in pairs if b in hand_links})
pairs += [list(p) for p in catcher_pairs]

js = params["joints"]
config = {
    "about": "Robot configuration beside the URDFs: end-effector variants, limit profiles, self-collision pairs. "
    "Generated by tools/make_robot_description.py.",
    "base_link": params["base_link"],
    "gravity": params["gravity"],
    "end_effectors": {
        "none": {"urdf": "panda_none.urdf", "tip_link": "panda_link8"},
        "hand": {"urdf": "panda_hand.urdf", "tip_link": "panda_hand_tcp"},
        "catcher": {"urdf": "panda_catcher.urdf", "tip_link": "panda_catcher"},
    },
    "limit_profiles": {
        "paper": {
            "velocity": [j["velocity_limit_paper"] for j in js],
            "effort": [j["effort_limit_paper"] for j in js],
        },
        "franka": {"velocity": [j["velocity_limit"] for j in js], "effort": [j["effort_limit"] for j in js]},
    },
    "ready_configuration": [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4],
    "floor_clearance": 0.001,
    "self_collision_pairs": pairs,
}
(OUT / "panda.json").write_text(json.dumps(config, indent=2) + "\n")
print("wrote", ", ".join(str(OUT / f"panda_{n}.urdf") for n in variants), "and", OUT / "panda.json")
