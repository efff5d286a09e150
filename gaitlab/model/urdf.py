"""URDF writer: a :class:`BodySpec` to ``urdf/wilson.urdf`` and ``urdf/wilson_rig.urdf``.

Every link frame is at its proximal joint and parallel to the trunk frame in the
neutral posture. Inertias come from the segment shapes (box trunk and feet, cylinder
thigh and shank, sphere connectors), or, for the links whose spec carries a model-given
:class:`gaitlab.model.body.LinkInertial` (a subject's OpenSim model, :mod:`gaitlab.model.osim`),
from that tensor, products of inertia included. Only the contact spheres have collision shapes.

The rig variant hangs the trunk from a fixed anchor through three passive prismatic
joints (x, y, z) and a fixed ``rig_mount`` joint: the trunk may translate but not
rotate, like the ceiling-hung exoskeleton frame of experiments 2 and 3. The rig joint
values are the trunk origin's position in the world.
"""

from __future__ import annotations

import os

from pathlib import Path

from gaitlab.model.body import LEG_JOINTS, SIDES, BodySpec, joint_axis, joint_limits_rad
from gaitlab.model.geometry import (
    CONNECTOR_RADIUS_M, JOINT_CHILD_LINK, SPHERE_MASS_KG, Shape, joint_origins_m, link_coms_m, link_shapes,
    sphere_link_name, sphere_sites,
)

#: Mass (kg) of each rig carriage link (each contact sphere link: :data:`SPHERE_MASS_KG`).
RIG_CARRIAGE_MASS_KG = 0.01
RIG_JOINTS = ("rig_x", "rig_y", "rig_z")
RIG_MOUNT_JOINT = "rig_mount"

_EFFORT_NM = 2000.0  # URDF effort field; the controller applies its own limits
_VELOCITY = 40.0


def _f(v: float) -> str:
    return f"{v:.9g}" if abs(v) > 1e-15 else "0"


def _vec(v) -> str:
    return " ".join(_f(float(x)) for x in v)


def _box_inertia(m, dx, dy, dz):
    return (m * (dy * dy + dz * dz) / 12, m * (dx * dx + dz * dz) / 12, m * (dx * dx + dy * dy) / 12)


def _cylinder_inertia(m, r, h):
    i = m * (3 * r * r + h * h) / 12
    return (i, i, m * r * r / 2)


def _sphere_inertia(m, r):
    i = 0.4 * m * r * r
    return (i, i, i)


def _link(name, mass, com, inertia, visual="", collision=""):
    """A link; ``inertia`` (ixx, iyy, izz) of a shape's principal axes or (ixx, iyy, izz, ixy, ixz, iyz)."""
    ixx, iyy, izz, ixy, ixz, iyz = tuple(inertia) + (0.0,) * (6 - len(inertia))
    return (
        f'  <link name="{name}">\n'
        f'    <inertial>\n      <origin xyz="{_vec(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(mass)}"/>\n'
        f'      <inertia ixx="{_f(ixx)}" ixy="{_f(ixy)}" ixz="{_f(ixz)}" iyy="{_f(iyy)}" iyz="{_f(iyz)}" '
        f'izz="{_f(izz)}"/>\n'
        f'    </inertial>\n{visual}{collision}  </link>\n'
    )


def _inertia(spec: BodySpec, link: str, from_shape):
    """The model-given tensor of ``link`` if the spec has one, else ``from_shape`` (principal moments)."""
    given = spec.link_inertial(link)
    return given.inertia_kg_m2 if given is not None else from_shape


def _geometry(kind, size):
    if kind == "box":
        return f'<box size="{_vec(size)}"/>'
    if kind == "cylinder":
        return f'<cylinder radius="{_f(size[0])}" length="{_f(size[1])}"/>'
    return f'<sphere radius="{_f(size[0])}"/>'


def _visual(kind, size, xyz, rgba):
    return (
        f'    <visual>\n      <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>\n'
        f'      <geometry>{_geometry(kind, size)}</geometry>\n'
        f'      <material name="{_MATERIALS[rgba]}"><color rgba="{rgba}"/></material>\n    </visual>\n'
    )


def _collision(kind, size, xyz):
    return (
        f'    <collision>\n      <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>\n'
        f'      <geometry>{_geometry(kind, size)}</geometry>\n    </collision>\n'
    )


def _joint(name, kind, parent, child, xyz, axis=None, limits=None):
    text = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    text += f'    <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>\n'
    if axis is not None:
        text += f'    <axis xyz="{_vec(axis)}"/>\n'
    if limits is not None:
        lo, hi, effort, vel = limits
        text += f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}" velocity="{_f(vel)}"/>\n'
        text += '    <dynamics damping="0" friction="0"/>\n'
    return text + "  </joint>\n"


SKIN = "0.85 0.72 0.55 1"
BONE = "0.35 0.45 0.75 1"
FOOT = "0.25 0.25 0.25 1"
SPHERE = "0.9 0.2 0.2 1"
_MATERIALS = {SKIN: "skin", BONE: "joint", FOOT: "foot", SPHERE: "sphere"}


def _shape_visual(shape: Shape, rgba: str) -> str:
    return _visual(shape.kind, shape.size_m, shape.centre_m, rgba)


def _leg(spec: BodySpec, side: str) -> str:
    legs = spec.legs()[side]
    out = []
    origins = joint_origins_m(spec, side)
    coms = link_coms_m(spec, side)
    shapes = link_shapes(spec)
    link = {j: f"{side}_{JOINT_CHILD_LINK[j]}" for j in JOINT_CHILD_LINK}
    parent = "trunk"
    for j in LEG_JOINTS:
        lo, hi = joint_limits_rad(j)
        out.append(_joint(f"{side}_{j}", "revolute", parent, link[j], origins[j],
                          joint_axis(side, j), (lo, hi, _EFFORT_NM, _VELOCITY)))
        parent = link[j]

    r_small = CONNECTOR_RADIUS_M
    out.append(_link(link["hip_yaw"], legs.hip_yaw_link, coms["hip_yaw_link"],
                     _sphere_inertia(legs.hip_yaw_link, r_small), _shape_visual(shapes["hip_yaw_link"], BONE)))
    out.append(_link(link["hip_roll"], legs.hip_roll_link, coms["hip_roll_link"],
                     _sphere_inertia(legs.hip_roll_link, r_small / 2)))
    lt, ls = spec.thigh_length_m, spec.shank_length_m
    out.append(_link(link["hip_pitch"], legs.thigh, coms["thigh"],
                     _inertia(spec, link["hip_pitch"], _cylinder_inertia(legs.thigh, spec.thigh_radius_m, lt)),
                     _shape_visual(shapes["thigh"], SKIN)))
    out.append(_link(link["knee"], legs.shank, coms["shank"],
                     _inertia(spec, link["knee"], _cylinder_inertia(legs.shank, spec.shank_radius_m, ls)),
                     _shape_visual(shapes["shank"], SKIN)))
    out.append(_link(link["ankle_pitch"], legs.ankle_link, coms["ankle_link"],
                     _inertia(spec, link["ankle_pitch"], _sphere_inertia(legs.ankle_link, r_small)),
                     _shape_visual(shapes["ankle_link"], BONE)))
    # Foot: a box from the heel to the toe joint, sole at -ankle_height.
    fl, fw, h = spec.foot_length_m, spec.foot_width_m, spec.ankle_height_m
    out.append(_link(link["ankle_roll"], legs.foot, coms["foot"],
                     _inertia(spec, link["ankle_roll"], _box_inertia(legs.foot, fl, fw, h)),
                     _shape_visual(shapes["foot"], FOOT)))
    lo, hi = joint_limits_rad("toe")
    out.append(_joint(f"{side}_toe", "revolute", link["ankle_roll"], link["toe"], origins["toe"],
                      joint_axis(side, "toe"), (lo, hi, _EFFORT_NM, _VELOCITY)))
    tl, r = spec.toe_length_m, spec.sphere_radius_m
    out.append(_link(link["toe"], legs.toe, coms["toe_link"],
                     _inertia(spec, link["toe"], _box_inertia(legs.toe, tl, fw, 2 * r)),
                     _shape_visual(shapes["toe_link"], FOOT)))
    for site in sphere_sites(spec, side):
        out.append(_joint(f"{site.link}_fixed", "fixed", site.parent, site.link, site.offset_m))
        rs = site.radius_m
        out.append(_link(site.link, SPHERE_MASS_KG, (0, 0, 0), _sphere_inertia(SPHERE_MASS_KG, rs),
                         _visual("sphere", (rs,), (0, 0, 0), SPHERE), _collision("sphere", (rs,), (0, 0, 0))))
    return "".join(out)


def _trunk(spec: BodySpec) -> str:
    d, w, lt = spec.trunk_depth_m, spec.hip_width_m, spec.trunk_length_m
    return _link("trunk", spec.trunk_mass_kg, link_coms_m(spec)["trunk"],
                 _inertia(spec, "trunk", _box_inertia(spec.trunk_mass_kg, d, w, lt)),
                 _shape_visual(link_shapes(spec)["trunk"], SKIN)
                 + _visual("cylinder", (0.03, w), (0, 0, 0), BONE).replace('rpy="0 0 0"', 'rpy="1.5707963 0 0"'))


def _rig() -> str:
    out = [_link("rig_anchor", 0.0, (0, 0, 0), (0, 0, 0))]
    parent = "rig_anchor"
    limits = {"rig_x": (-100.0, 100.0), "rig_y": (-10.0, 10.0), "rig_z": (0.0, 3.0)}
    for name, axis in zip(RIG_JOINTS, ((1, 0, 0), (0, 1, 0), (0, 0, 1))):
        child = f"{name}_link"
        lo, hi = limits[name]
        out.append(_joint(name, "prismatic", parent, child, (0, 0, 0), axis, (lo, hi, 0.0, 100.0)))
        out.append(_link(child, RIG_CARRIAGE_MASS_KG, (0, 0, 0), _sphere_inertia(RIG_CARRIAGE_MASS_KG, 0.05)))
        parent = child
    out.append(_joint(RIG_MOUNT_JOINT, "fixed", parent, "trunk", (0, 0, 0)))
    return "".join(out)


def urdf_text(spec: BodySpec, rig: bool = False) -> str:
    """The URDF of ``spec``: free-floating trunk, or trunk on the x/y/z rig if ``rig``."""
    name = f"{spec.name}_rig" if rig else spec.name
    body = (_rig() if rig else "") + _trunk(spec) + "".join(_leg(spec, s) for s in SIDES)
    header = (f'<?xml version="1.0"?>\n<!-- Generated by gaitlab.model.urdf from body spec '
              f'"{spec.name}" ({spec.total_mass_kg():.3f} kg); do not edit: run `make urdf`. -->\n')
    return f'{header}<robot name="{name}">\n{body}</robot>\n'


def write_urdf(spec: BodySpec, path: Path, rig: bool = False) -> Path:
    """Write the URDF of ``spec`` to ``path`` and return the path.

    Written to a temporary file beside it and renamed into place, so a process loading ``path``
    while another writes it reads a whole file, never a partial one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(urdf_text(spec, rig))
    os.replace(tmp, path)
    return path


__all__ = ["RIG_CARRIAGE_MASS_KG", "RIG_JOINTS", "RIG_MOUNT_JOINT", "SPHERE_MASS_KG", "sphere_link_name", "urdf_text",
           "write_urdf"]
