"""Generate the M4 URDF from flightstack.model.m4 (the only source of numbers).

URDF/pybullet frames are z-up: the base link frame is FLU (x forward, y left, z up) with its
origin at the hip-plane centre; sitl/frames.py converts to NED/FRD. Per leg i (0..3):

    base --sag_i (revolute, at the hip)--> leg_i --front_i (revolute, at the leg end)--> rotor_i

With both joints at zero every child frame is parallel to the base frame. The sagittal axis
is FLU (0, fore, 0), so positive phi swings the leg end down; the frontal axis is the leg's
long axis, FLU (-side, 0, 0), so positive psi tilts the rotor axis (+z of rotor_i) inward.
That reproduces m4.rotor_geometry exactly (checked by tests/sitl/test_urdf.py).
Articulation "sagittal" makes the frontal joints fixed (psi held at 0).
"""
from __future__ import annotations

import math
import os
import threading

from flightstack.model.m4 import LEG_FORE, LEG_SIDE, N_ROTORS, M4Model

ARTICULATIONS = ("full", "sagittal")

_COLOURS = {"body": "0.2 0.2 0.25 1", "leg": "0.6 0.6 0.6 1", "rotor": "0.9 0.4 0.1 1"}


def _f(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _inertial(mass: float, ixx: float, iyy: float, izz: float, xyz=(0.0, 0.0, 0.0)) -> str:
    return (f'    <inertial><origin xyz="{_vec(xyz)}" rpy="0 0 0"/><mass value="{_f(mass)}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/></inertial>\n')


def leg_radius_m(model: M4Model) -> float:
    """The model has no leg tube radius: the tube is as thick as the rotor disc."""
    return model.rotor_thickness_m / 2


def urdf_text(model: M4Model, articulation: str = "full") -> str:
    if articulation not in ARTICULATIONS:
        raise ValueError(f"articulation must be one of {ARTICULATIONS}, got {articulation!r}")
    lim = model.limits
    a, b, c = model.body_size_m
    ib = model.body_inertia_kgm2
    L = model.leg_length_m
    rl = leg_radius_m(model)
    ml = model.leg_link_mass_kg
    mr = model.rotor_mass_kg
    R, h = model.rotor_radius_m, model.rotor_thickness_m
    out = ['<?xml version="1.0"?>\n<robot name="m4">\n',
           f'  <material name="body"><color rgba="{_COLOURS["body"]}"/></material>\n',
           f'  <material name="leg"><color rgba="{_COLOURS["leg"]}"/></material>\n',
           f'  <material name="rotor"><color rgba="{_COLOURS["rotor"]}"/></material>\n',
           '  <link name="base">\n',
           _inertial(model.body_mass_kg, ib[0, 0], ib[1, 1], ib[2, 2]),
           f'    <visual><geometry><box size="{_vec((a, b, c))}"/></geometry><material name="body"/></visual>\n',
           f'    <collision><geometry><box size="{_vec((a, b, c))}"/></geometry></collision>\n',
           '  </link>\n']
    limit = (f'<limit lower="{_f(lim.joint_min_rad)}" upper="{_f(lim.joint_max_rad)}" '
             f'effort="{_f(model.joint_torque_max_Nm)}" velocity="{_f(1e3)}"/>')
    for i in range(N_ROTORS):
        fore, side = LEG_FORE[i], LEG_SIDE[i]
        hip = model.hip_position_B(i)
        hip_flu = (hip[0], -hip[1], -hip[2])
        # Thin rod along the leg (x of the leg frame), centre half-way out.
        i_axial = ml * rl * rl / 2
        i_perp = ml * (3 * rl * rl + L * L) / 12
        rod_origin = f'<origin xyz="{_vec((fore * L / 2, 0, 0))}" rpy="0 {_f(math.pi / 2)} 0"/>'
        out += [
            f'  <link name="leg_{i}">\n',
            _inertial(ml, i_axial, i_perp, i_perp, (fore * L / 2, 0.0, 0.0)),
            f'    <visual>{rod_origin}<geometry><cylinder radius="{_f(rl)}" length="{_f(L)}"/></geometry>'
            '<material name="leg"/></visual>\n',
            '  </link>\n',
            f'  <joint name="sag_{i}" type="revolute"><parent link="base"/><child link="leg_{i}"/>'
            f'<origin xyz="{_vec(hip_flu)}" rpy="0 0 0"/><axis xyz="0 {fore} 0"/>{limit}</joint>\n',
        ]
        i_spin = mr * R * R / 2
        i_diam = mr * (3 * R * R + h * h) / 12
        cyl = f'<geometry><cylinder radius="{_f(R)}" length="{_f(h)}"/></geometry>'
        out += [
            f'  <link name="rotor_{i}">\n',
            _inertial(mr, i_diam, i_diam, i_spin),
            f'    <visual>{cyl}<material name="rotor"/></visual>\n',
            f'    <collision>{cyl}</collision>\n',
            '  </link>\n',
        ]
        front_origin = f'<origin xyz="{_vec((fore * L, 0, 0))}" rpy="0 0 0"/>'
        if articulation == "full":
            out.append(f'  <joint name="front_{i}" type="revolute"><parent link="leg_{i}"/>'
                       f'<child link="rotor_{i}"/>{front_origin}<axis xyz="{-side} 0 0"/>{limit}</joint>\n')
        else:
            out.append(f'  <joint name="front_{i}" type="fixed"><parent link="leg_{i}"/>'
                       f'<child link="rotor_{i}"/>{front_origin}</joint>\n')
    out.append('</robot>\n')
    return "".join(out)


def write_urdf(model: M4Model, articulation: str, path) -> str:
    """Write the URDF to `path` (a file, or a directory to put m4_<articulation>.urdf in);
    returns the file path."""
    path = os.fspath(path)
    if os.path.isdir(path):
        path = os.path.join(path, f"m4_{articulation}.urdf")
    text = urdf_text(model, articulation)
    tmp = f"{path}.{os.getpid()}.{threading.get_ident()}.tmp"  # plants may share a directory
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)
    return path
