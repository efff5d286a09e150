"""A subject's scaled OpenSim model (``.osim``) read into a Wilson :class:`BodySpec`.

``read_subject(path)`` keeps Wilson's kinematic structure (hip axes meeting at the hip
centre, ankle axes at the ankle centre: the closed-form IK of :mod:`gaitlab.model.ik` needs
it) and takes the lengths, masses, centres of mass and inertia tensors from the model.
Both model families are read: gait2392/2354 (and the Hamner full body: CustomJoints
``hip``, ``knee``, ``ankle``, ``subtalar``, ``mtp``, ``back``, arms) and Rajagopal (patella
bodies, ``walker_knee``, no arms or arms), OpenSim 3 and 4 files (:mod:`gaitlab.model.osim_xml`).

The pose. Every coordinate of the leg joints (the joints into femur, tibia, talus, calcn,
toes) is 0, Wilson's neutral posture (the Rajagopal knee's flexion-dependent translation
taken at 0); the other coordinates (lumbar, arms, neck) sit at their ``default_value`` unless
``trunk_pose_rad`` sets them; coupled coordinates (the patella's) follow their
CoordinateCouplerConstraint.

Axes. OpenSim's pelvis frame (x forward, y up, z right) in that pose becomes Wilson's trunk
frame (x forward, y left, z up): ``x_w = x, y_w = -z, z_w = y``.

The mapping (each rule is also written into ``SubjectBody.provenance``):

- trunk frame origin = midpoint of the two hip joint centres; ``hip_width_m`` = their distance.
- ``thigh_length_m`` = hip centre → knee centre, ``shank_length_m`` = knee centre → ankle
  centre (each joint's centre is the origin of its child-side frame in the pose), mean of
  the two sides (the provenance keeps both).
- the foot (Delp's foot in both families: the calcaneus frame's origin at the heel's
  posterior-inferior point, the mtp centre at the metatarsal heads): ``heel_behind_ankle_m`` =
  the calcn origin behind the ankle centre; toe joint = the mtp centre's distance forward
  of the ankle centre (so ``foot_length_m`` = calcn origin → mtp); ``toe_length_m`` = twice the
  toes' CoM forward of the mtp (a uniform toe; 0.22 / 0.78 of the foot if the toes' CoM is
  not ahead of the mtp); ``ankle_height_m`` = the larger of the ankle centre's height above the
  calcn origin (the sole cannot cut the heel bone) and Winter's ankle height 0.039 H, with H
  the stature Winter's proportions give the legs, H = (thigh + shank) / (0.245 + 0.246);
  ``foot_width_m`` = Winter's 0.055 H (the joints do not say the foot's width).
- masses, CoMs, inertias: each Wilson link lumps the bodies below its joint down to the next
  leg joint (parallel-axis theorem about the lumped CoM): trunk = pelvis and everything else
  not in a leg (torso, head, arms; a CoM that may sit ahead of or behind the hips, not only
  above them); thigh = femur (+ patella), shank = tibia, ankle link = talus, foot = calcn,
  toe = toes. Wilson's hip connector links get token masses (0.1 % and 0.025 % of the body)
  out of the thigh's, placed so thigh + connectors keep the femur's mass and first moment;
  the link masses sum to the model's total mass. The thigh and shank are turned by the
  smallest rotation that puts their joint-to-joint line on Wilson's vertical link axis
  (about 1° in the development models); the other links keep the model's orientation.
- contact spheres: Wilson's eight per foot, their fore-aft places scaled with the heel, the
  forefoot and the toe and their medial offsets with the foot width; radius 0.01 m × H / 1.75 m
  (as :func:`gaitlab.model.body.anthropometric`), the heel's 0.15 m × H / 1.75 m (a shod heel's roll,
  docs/design.md "A heel of its own"). Visual sizes (trunk box, limb radii) follow H.

Units: m, kg, kg·m².
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, fields, is_dataclass, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from gaitlab.errors import InputError
from gaitlab.model.body import DEFAULT_SPHERES, SIDES, BodySpec, LegMasses, LinkInertial
from gaitlab.model.osim_xml import OsimModel, read_osim

#: Wilson's axes from OpenSim's (rows: Wilson x, y, z in OpenSim x, y, z).
WILSON_FROM_OPENSIM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: Wilson's leg links, the OpenSim body (``<body>_<side>``) that starts each, and the joint into it.
LEG_CHAIN = (("thigh", "femur", "hip"), ("shank", "tibia", "knee"), ("ankle_link", "talus", "ankle"),
             ("foot", "calcn", "subtalar"), ("toe_link", "toes", "mtp"))
#: Winter (2009) Table 4.1: thigh and leg lengths, ankle height and foot width per stature.
WINTER_LEG_PER_HEIGHT = 0.245 + 0.246
WINTER_ANKLE_HEIGHT_PER_HEIGHT = 0.039
WINTER_FOOT_WIDTH_PER_HEIGHT = 0.055
#: Hip connector links' token masses, fractions of the body mass (as the anthropometric preset).
CONNECTOR_FRACTIONS = (0.001, 0.00025)
#: Wilson's default foot (body.py): heel behind the ankle, toe joint ahead of it, toe length, width, m.
_WILSON_FOOT = (0.05, 0.12, 0.05, 0.09)


@dataclass(frozen=True)
class UpperBody:
    """The subject's trunk as its parts (what a trial's pelvis and lumbar angles move), in the trunk axes from
    the trunk origin.

    Attributes
    ----------
    pelvis_origin_m : (3,) the pelvis frame's origin (OpenSim's ``pelvis_t*`` point) relative to the hip centres'
        midpoint, m.
    pelvis_mass_kg, pelvis_com_m : the pelvis body and its CoM (3,), kg, m.
    torso_mass_kg, torso_com_m : the torso and every body above it (head, arms), lumped, and their CoM (3,), kg, m.
    back_joint_m : (3,) the back joint's centre (where the torso turns by the lumbar angles), m.
    back_frame : (3, 3) the back joint's frame in the trunk axes (the lumbar Z-X-Y rotations are about its axes).
    """

    pelvis_origin_m: tuple
    pelvis_mass_kg: float
    pelvis_com_m: tuple
    torso_mass_kg: float
    torso_com_m: tuple
    back_joint_m: tuple
    back_frame: tuple


@dataclass(frozen=True)
class SubjectBody:
    """A subject's body read from an OpenSim model.

    Attributes
    ----------
    spec : the Wilson body (name ``osim-<file stem>-<8 hex of the file's SHA-256>``, unique per file and pose).
    mass_kg : the model's total mass (the subject's bodies), kg.
    family : "rajagopal", "gait2392" (the gait2392/2354 layout) or "other".
    source : the .osim path.
    provenance : JSON-able: where each number of ``spec`` came from (bodies, joints, rules).
    upper_body : the trunk's parts (:class:`UpperBody`): where a trial's pelvis path puts the hips and the
        trunk's CoM.
    """

    spec: BodySpec
    mass_kg: float
    family: str
    source: Path
    provenance: dict
    upper_body: UpperBody | None = None


def _family(model: OsimModel) -> str:
    names = {j.name for j in model.joints.values()}
    if any(n.startswith("walker_knee") for n in names) or any(b.startswith("patella") for b in model.bodies):
        return "rajagopal"
    return "gait2392" if {"knee_r", "knee_l"} <= names else "other"


def _check_layout(model: OsimModel) -> None:
    """Refuse a model without the bodies and the leg chain Wilson is built from."""
    need = ["pelvis", "torso"] + [f"{body}_{s}" for s in ("r", "l") for _, body, _ in LEG_CHAIN]
    missing = [b for b in need if b not in model.bodies]
    if missing:
        raise InputError(f"{model.path}: no body {missing[0]!r} (a subject model needs {', '.join(need)}); "
                         f"its bodies: {', '.join(model.bodies)}")
    for s in ("r", "l"):
        parent = "pelvis"
        for link, body, joint in LEG_CHAIN:
            child = f"{body}_{s}"
            j = model.joints.get(child)
            if j is None or j.parent != parent:
                raise InputError(f"{model.path}: no {joint} joint from {parent!r} to {child!r} (found "
                                 f"{'none' if j is None else repr(j.name) + ' from ' + repr(j.parent)}): "
                                 f"Wilson's {s} {link} needs it")
            parent = child
    if "torso" not in model.poses_in("pelvis", model.pose_values()):
        raise InputError(f"{model.path}: body 'torso' does not hang from the pelvis")


def _groups(model: OsimModel, poses: dict) -> dict[str, str]:
    """The Wilson link ("trunk", "l_thigh", ...) each body below the pelvis is lumped into."""
    starts = {f"{body}_{s}": f"{s}_{link}" for s in SIDES for link, body, _ in LEG_CHAIN}
    group, stack = {"pelvis": "trunk"}, ["pelvis"]
    while stack:
        parent = stack.pop()
        for child in model.children(parent):
            if child in poses:
                group[child] = starts.get(child, group[parent])
                stack.append(child)
    return group


def _align(direction_w: np.ndarray) -> np.ndarray:
    """The smallest rotation taking the unit of ``direction_w`` onto Wilson's -z (a link's axis)."""
    u = direction_w / np.linalg.norm(direction_w)
    target = np.array([0.0, 0.0, -1.0])
    axis = np.cross(u, target)
    s, c = np.linalg.norm(axis), float(u @ target)
    if s < 1e-15:
        return np.eye(3)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]]) / s
    angle = np.arctan2(s, c)
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def lump(model: OsimModel, poses: dict, bodies: list[str], origin_os: np.ndarray, to_link: np.ndarray):
    """Mass (kg), CoM (3,) and inertia about the CoM (3, 3) of ``bodies`` together, in a link frame.

    ``poses``: (R, p) of each body in the pelvis (OpenSim axes); ``origin_os``: the link frame's
    origin there; ``to_link``: the rotation from the pelvis's OpenSim axes to the link's axes.
    Parallel-axis theorem: I = Σ R_b I_b R_bᵀ + m_b (|d_b|² E − d_b d_bᵀ), d_b = c_b − c.
    """
    m = np.array([model.bodies[b].mass_kg for b in bodies])
    c_b = np.array([poses[b][1] + poses[b][0] @ model.bodies[b].com_m for b in bodies])
    i_b = np.array([poses[b][0] @ model.bodies[b].inertia_kg_m2 @ poses[b][0].T for b in bodies])
    mass = float(m.sum())
    c = (m[:, None] * c_b).sum(axis=0) / mass
    d = c_b - c
    inertia = i_b.sum(axis=0) + np.einsum("b,bij->ij", m, np.einsum("bk,bk->b", d, d)[:, None, None] * np.eye(3)
                                          - np.einsum("bi,bj->bij", d, d))
    return mass, to_link @ (c - origin_os), to_link @ inertia @ to_link.T


def _inertial(com: np.ndarray, tensor: np.ndarray) -> LinkInertial:
    t = 0.5 * (tensor + tensor.T)
    return LinkInertial(tuple(float(v) for v in com),
                        tuple(float(v) for v in (t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2])))


def _as_urdf_stores(value):
    """``value`` (a spec, its parts, a float) with every float at the URDF's 9 significant digits, so the spec,
    the URDF, pinocchio and the hand-written kinematics (ik.py) hold the same numbers."""
    if isinstance(value, float):
        return float(f"{value:.9g}")
    if isinstance(value, tuple):
        return tuple(_as_urdf_stores(v) for v in value)
    if is_dataclass(value):
        return replace(value, **{f.name: _as_urdf_stores(getattr(value, f.name)) for f in fields(value)})
    return value


def _rounded(value):
    return [round(float(v), 9) for v in np.ravel(value)] if np.ndim(value) else round(float(value), 9)


def _parallel_axis(d: np.ndarray) -> np.ndarray:
    """The parallel-axis term per kg of a point at offset ``d`` (3,): |d|² E − d dᵀ."""
    return float(d @ d) * np.eye(3) - np.outer(d, d)


def _leg(model: OsimModel, poses: dict, group: dict, origin: np.ndarray, side: str, mass_kg: float):
    """One leg: its lengths and landmarks (dict), :class:`LegMasses` and (link, LinkInertial) pairs."""
    to_w = WILSON_FROM_OPENSIM

    def centre(body: str) -> np.ndarray:  # the joint into ``body``: its child-side frame's origin, trunk axes
        r, p = poses[body]
        return to_w @ (p + r @ model.joints[body].frame_in_child[1] - origin)

    pts = {name: centre(f"{body}_{side}") for _, body, name in LEG_CHAIN}
    heel = to_w @ (poses[f"calcn_{side}"][1] - origin)
    turn = {"thigh": _align(pts["knee"] - pts["hip"]), "shank": _align(pts["ankle"] - pts["knee"])}
    link_origin = {"thigh": "hip", "shank": "knee", "ankle_link": "ankle", "foot": "ankle", "toe_link": "mtp"}
    values = {"thigh_m": float(np.linalg.norm(pts["knee"] - pts["hip"])),
              "shank_m": float(np.linalg.norm(pts["ankle"] - pts["knee"])),
              "heel_behind_m": float(pts["ankle"][0] - heel[0]),
              "toe_joint_x_m": float(pts["mtp"][0] - pts["ankle"][0]),
              "ankle_above_heel_m": float(pts["ankle"][2] - heel[2]),
              "tilt_deg": {k: float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1))))
                           for k, r in turn.items()}, "links": {}}
    seg = {}
    for link, body, _ in LEG_CHAIN:
        bodies = [b for b, g in group.items() if g == f"{side}_{link}"]
        seg[link] = lump(model, poses, bodies, origin + to_w.T @ pts[link_origin[link]],
                         turn.get(link, np.eye(3)) @ to_w)
        values["links"][link] = {"bodies": bodies, "joint": model.joints[f"{body}_{side}"].name,
                                 "origin": f"{link_origin[link]} centre"}
    # the hip connectors' token masses out of the thigh, at the hip centre (the thigh frame's origin), keeping
    # the femur's mass and first moment; their spin inertia (< 1e-4 of the thigh's) is left out
    m_th, c_th, i_th = seg["thigh"]
    m_conn = [f * mass_kg for f in CONNECTOR_FRACTIONS]
    m_t = m_th - sum(m_conn)
    c_t = c_th * m_th / m_t
    seg["thigh"] = (m_t, c_t, i_th - m_t * _parallel_axis(c_t - c_th) - sum(m_conn) * _parallel_axis(c_th))
    toes_x = float(seg["toe_link"][1][0])
    foot = values["heel_behind_m"] + values["toe_joint_x_m"]
    values["toe_length_m"] = 2 * toes_x if toes_x > 0.005 else 0.22 / 0.78 * foot
    masses = LegMasses(m_conn[0], m_conn[1], *(float(seg[k][0]) for k, _, _ in LEG_CHAIN))
    return values, masses, [(f"{side}_{k}", _inertial(seg[k][1], seg[k][2])) for k, _, _ in LEG_CHAIN]


def _scaled_spheres(mean: dict, foot_width_m: float) -> tuple:
    """Wilson's spheres with the subject's foot: heel, forefoot and toe fore-aft, the width medially."""
    heel0, toe_x0, toe0, width0 = _WILSON_FOOT
    return tuple(replace(
        sp, medial_m=sp.medial_m * foot_width_m / width0,
        x_m=sp.x_m * (mean["toe_length_m"] / toe0 if sp.on_toe else
                      (mean["heel_behind_m"] / heel0 if sp.x_m < 0 else mean["toe_joint_x_m"] / toe_x0)))
        for sp in DEFAULT_SPHERES)


def read_subject(path: str | Path, *, trunk_pose_rad: Mapping[str, float] | None = None) -> SubjectBody:
    """The :class:`SubjectBody` of the OpenSim model at ``path`` (the module docstring gives the mapping).

    ``trunk_pose_rad``: values (rad, or m for translations) of non-leg coordinates (e.g. ``lumbar_extension``)
    that set the pose the trunk's bodies are lumped in; the rest keep their ``default_value``.
    """
    path = Path(path)
    model = read_osim(path)
    _check_layout(model)
    leg_coords = {c for s in SIDES for _, body, _ in LEG_CHAIN for c in model.joints[f"{body}_{s}"].coordinates}
    pose = {k: float(v) for k, v in (trunk_pose_rad or {}).items()}
    if set(pose) & leg_coords:
        raise InputError(f"trunk_pose_rad sets leg coordinate {sorted(set(pose) & leg_coords)[0]!r}: "
                         f"the legs stay at 0")
    q = model.pose_values({**{c: 0.0 for c in leg_coords}, **pose})
    poses = model.poses_in("pelvis", q)
    group = _groups(model, poses)
    mass_kg = float(sum(model.bodies[b].mass_kg for b in group))
    hips = {s: poses[f"femur_{s}"][1] + poses[f"femur_{s}"][0] @ model.joints[f"femur_{s}"].frame_in_child[1]
            for s in SIDES}
    origin = 0.5 * (hips["l"] + hips["r"])
    trunk_bodies = [b for b, g in group.items() if g == "trunk"]
    trunk_m, trunk_c, trunk_i = lump(model, poses, trunk_bodies, origin, WILSON_FROM_OPENSIM)
    if trunk_c[2] <= 0:
        raise InputError(f"{path}: the trunk's CoM is {trunk_c[2]:.3f} m above the hips; check the model's torso")
    legs = {s: _leg(model, poses, group, origin, s, mass_kg) for s in SIDES}
    side_values = {s: legs[s][0] for s in SIDES}
    inertials = dict([("trunk", _inertial(trunk_c, trunk_i))] + legs["l"][2] + legs["r"][2])
    mean = {k: float(np.mean([side_values[s][k] for s in SIDES])) for k in
            ("thigh_m", "shank_m", "heel_behind_m", "toe_joint_x_m", "ankle_above_heel_m", "toe_length_m")}
    height = (mean["thigh_m"] + mean["shank_m"]) / WINTER_LEG_PER_HEIGHT
    foot_width = WINTER_FOOT_WIDTH_PER_HEIGHT * height
    scale = height / 1.75
    com_fraction = {k: float(np.mean([-inertials[f"{s}_{k}"].com_m[2] for s in SIDES]) / mean[f"{k}_m"])
                    for k in ("thigh", "shank")}
    digest = hashlib.sha256(path.read_bytes() + json.dumps(sorted(pose.items())).encode()).hexdigest()[:8]
    spec = _as_urdf_stores(BodySpec(
        name=f"osim-{re.sub(r'[^A-Za-z0-9_.-]+', '_', path.stem)}-{digest}",
        trunk_length_m=0.470 * height, trunk_depth_m=0.15 * scale,
        hip_width_m=float(np.linalg.norm(hips["l"] - hips["r"])),
        thigh_length_m=mean["thigh_m"], shank_length_m=mean["shank_m"],
        ankle_height_m=max(mean["ankle_above_heel_m"], WINTER_ANKLE_HEIGHT_PER_HEIGHT * height),
        foot_length_m=mean["heel_behind_m"] + mean["toe_joint_x_m"], toe_length_m=mean["toe_length_m"],
        heel_behind_ankle_m=mean["heel_behind_m"], foot_width_m=foot_width, sphere_radius_m=0.01 * scale,
        trunk_mass_kg=trunk_m, trunk_com_height_m=float(trunk_c[2]),
        thigh_com_fraction=com_fraction["thigh"], shank_com_fraction=com_fraction["shank"],
        thigh_radius_m=0.06 * scale, shank_radius_m=0.045 * scale, left=legs["l"][1], right=legs["r"][1],
        spheres=_scaled_spheres(mean, foot_width), heel_radius_m=0.15 * scale, inertials=tuple(inertials.items())))
    provenance = _provenance(model, q, pose, leg_coords, group, side_values, spec, height, trunk_bodies, mass_kg)
    return SubjectBody(spec=spec, mass_kg=mass_kg, family=_family(model), source=path, provenance=provenance,
                       upper_body=_upper_body(model, poses, trunk_bodies, origin))


def _upper_body(model: OsimModel, poses: dict, trunk_bodies: list[str], origin: np.ndarray) -> UpperBody:
    """The trunk's parts in the trunk frame: the pelvis alone, the torso with every body above it."""
    to_w = WILSON_FROM_OPENSIM
    torso_group = [b for b in trunk_bodies if b != "pelvis"]
    m_p, c_p, _ = lump(model, poses, ["pelvis"], origin, to_w)
    m_t, c_t, _ = lump(model, poses, torso_group, origin, to_w)
    back = model.joints["torso"]
    r_pf, p_pf = back.frame_in_parent
    return UpperBody(pelvis_origin_m=tuple(float(v) for v in to_w @ (-origin)), pelvis_mass_kg=m_p,
                     pelvis_com_m=tuple(float(v) for v in c_p), torso_mass_kg=m_t,
                     torso_com_m=tuple(float(v) for v in c_t),
                     back_joint_m=tuple(float(v) for v in to_w @ (p_pf - origin)),
                     back_frame=tuple(tuple(float(v) for v in row) for row in to_w @ r_pf @ to_w.T))


def _provenance(model, q, pose, leg_coords, group, side_values, spec, height, trunk_bodies, mass_kg) -> dict:
    """The JSON-able record of where each number of ``spec`` came from."""
    joint = {name: {s: model.joints[f"{body}_{s}"].name for s in SIDES} for _, body, name in LEG_CHAIN}
    per_side = lambda key: {s: _rounded(side_values[s][key]) for s in SIDES}  # noqa: E731
    ignored = sorted(set(model.bodies) - set(group))
    root_coords = set(model.joints["pelvis"].coordinates) if "pelvis" in model.joints else set()  # ground -> pelvis
    return {
        "source": str(model.path), "opensim_version": model.version, "family": _family(model),
        "model_mass_kg": _rounded(mass_kg), "ignored_bodies": ignored,
        "pose": {"leg_coordinates": "0 (Wilson's neutral posture): " + ", ".join(sorted(leg_coords)),
                 "other_coordinates_rad_or_m": {k: _rounded(v) for k, v in q.items() if k not in leg_coords
                                                and k not in root_coords},
                 "set_by_caller": {k: _rounded(v) for k, v in pose.items()}},
        "axes": "Wilson x = OpenSim pelvis x, y = -z, z = y (the model's pose above)",
        "joints": joint,
        "hip_width_m": {"value": _rounded(spec.hip_width_m), "rule": "distance between the hip joint centres",
                        "from": f"{joint['hip']['l']}, {joint['hip']['r']} in the pelvis"},
        "thigh_length_m": {"value": _rounded(spec.thigh_length_m), "per_side": per_side("thigh_m"),
                           "rule": "hip centre -> knee centre, mean of the sides", "from": joint["knee"]},
        "shank_length_m": {"value": _rounded(spec.shank_length_m), "per_side": per_side("shank_m"),
                           "rule": "knee centre -> ankle centre, mean of the sides", "from": joint["ankle"]},
        "heel_behind_ankle_m": {"value": _rounded(spec.heel_behind_ankle_m), "per_side": per_side("heel_behind_m"),
                                "rule": "calcn frame origin (the heel) behind the ankle centre"},
        "foot_length_m": {"value": _rounded(spec.foot_length_m), "per_side_toe_joint_x_m": per_side("toe_joint_x_m"),
                          "rule": "calcn origin -> mtp centre along x", "from": joint["mtp"]},
        "toe_length_m": {"value": _rounded(spec.toe_length_m), "per_side": per_side("toe_length_m"),
                         "rule": "twice the toes' CoM ahead of the mtp centre (0.22/0.78 of the foot if not ahead)"},
        "ankle_height_m": {"value": _rounded(spec.ankle_height_m), "per_side_above_calcn_origin_m":
                           per_side("ankle_above_heel_m"),
                           "winter_m": _rounded(WINTER_ANKLE_HEIGHT_PER_HEIGHT * height),
                           "rule": "max(ankle centre above the calcn origin, Winter 0.039 H)"},
        "stature_estimate_m": {"value": _rounded(height), "rule": "(thigh + shank) / (0.245 + 0.246), Winter"},
        "foot_width_m": {"value": _rounded(spec.foot_width_m), "rule": "Winter 0.055 H (not in the model)"},
        "sphere_radius_m": {"value": _rounded(spec.sphere_radius_m), "rule": "0.01 m x H / 1.75 m"},
        "heel_radius_m": {"value": _rounded(spec.heel_radius_m), "rule": "0.15 m x H / 1.75 m (a shod heel's roll)"},
        "visual_only": "trunk_length_m = 0.470 H, trunk_depth_m, thigh/shank radii = Wilson's x H / 1.75 m",
        "trunk": {"bodies": trunk_bodies, "mass_kg": _rounded(spec.trunk_mass_kg),
                  "com_m": _rounded(spec.link_inertial("trunk").com_m),
                  "inertia_kg_m2": _rounded(spec.link_inertial("trunk").inertia_kg_m2),
                  "rule": "lumped (parallel-axis) about its CoM; CoM from the hip-centre midpoint"},
        "legs": {s: {"thigh_tilt_deg": _rounded(side_values[s]["tilt_deg"]["thigh"]),
                     "shank_tilt_deg": _rounded(side_values[s]["tilt_deg"]["shank"]),
                     "links": {k: {**v, "mass_kg": _rounded(getattr(spec.legs()[s], k if k != "toe_link" else "toe")),
                                   "com_m": _rounded(spec.link_inertial(f"{s}_{k}").com_m),
                                   "inertia_kg_m2": _rounded(spec.link_inertial(f"{s}_{k}").inertia_kg_m2)}
                               for k, v in side_values[s]["links"].items()},
                     "connectors_kg": [_rounded(spec.legs()[s].hip_yaw_link), _rounded(spec.legs()[s].hip_roll_link)]}
                 for s in SIDES},
        "connector_rule": "hip yaw/roll links 0.1 % / 0.025 % of the body mass at the hip centre, out of the thigh's "
                          "(thigh + connectors keep the femur's mass and first moment)",
        "segment_alignment": "thigh and shank turned so their joint-to-joint line is Wilson's link axis",
    }


__all__ = ["LEG_CHAIN", "SubjectBody", "UpperBody", "WILSON_FROM_OPENSIM", "lump", "read_subject"]
