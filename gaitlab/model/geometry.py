"""Wilson's geometry from its :class:`BodySpec`: the one place it is derived.

Link names, joint origins, link inertials (mass and CoM), visual shapes, the contact
spheres' sites and the sole's landmarks. :mod:`gaitlab.model.urdf` writes these into the
URDF (the source of truth that :class:`gaitlab.model.dynamics.BodyModel` and the
simulator load); every other module asks here (or the BodyModel) instead of reading
``spec.spheres`` or the segment offsets itself.

Frames: every link frame sits at its proximal joint, parallel to the trunk frame in the
neutral posture (docs/design.md). Units: m, kg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.model.body import LEG_JOINTS, LEG_LINKS, SIDES, BodySpec

#: The child link of each joint of a leg (prefix ``<side>_``).
JOINT_CHILD_LINK = dict(zip(LEG_JOINTS + ("toe",), LEG_LINKS))

#: The 15 body links (trunk first, then each leg in chain order): the simulator's log order.
BODY_LINKS = ("trunk",) + tuple(f"{s}_{k}" for s in SIDES for k in LEG_LINKS)

#: Mass (kg) of each contact-sphere link.
SPHERE_MASS_KG = 0.001


def sphere_link_name(side: str, sphere: str) -> str:
    """Link name of a contact sphere, e.g. ``l_sphere_heel``."""
    return f"{side}_sphere_{sphere}"


def medial_sign(side: str) -> float:
    """World-y sign of the medial direction (toward the midline) of a leg: -1 left, +1 right."""
    return -1.0 if side == "l" else 1.0


def joint_origins_m(spec: BodySpec, side: str) -> dict[str, tuple[float, float, float]]:
    """Origin (m) of each joint of a leg in its parent link frame: the six LEG_JOINTS, then ``"toe"``."""
    return {
        "hip_yaw": (0.0, spec.hip_y_m(side), 0.0),
        "hip_roll": (0.0, 0.0, 0.0),
        "hip_pitch": (0.0, 0.0, 0.0),
        "knee": (0.0, 0.0, -spec.thigh_length_m),
        "ankle_pitch": (0.0, 0.0, -spec.shank_length_m),
        "ankle_roll": (0.0, 0.0, 0.0),
        "toe": (spec.toe_joint_x_m, 0.0, spec.sphere_center_z_m),
    }


def link_coms_m(spec: BodySpec, side: str = "l") -> dict[str, tuple[float, float, float]]:
    """CoM (m) of each body link in its own frame (``trunk`` and the LEG_LINKS names of leg ``side``), spheres not
    included: the spec's model-given inertials where it has them (:meth:`BodySpec.link_inertial`), else derived
    from the link lengths (the trunk's is the same for either side)."""
    derived = {
        "trunk": (0.0, 0.0, spec.trunk_com_height_m),
        "hip_yaw_link": (0.0, 0.0, 0.0),
        "hip_roll_link": (0.0, 0.0, 0.0),
        "thigh": (0.0, 0.0, -spec.thigh_com_fraction * spec.thigh_length_m),
        "shank": (0.0, 0.0, -spec.shank_com_fraction * spec.shank_length_m),
        "ankle_link": (0.0, 0.0, 0.0),
        "foot": (spec.foot_length_m / 2 - spec.heel_behind_ankle_m, 0.0, -spec.ankle_height_m / 2),
        "toe_link": (spec.toe_length_m / 2, 0.0, 0.0),
    }
    out = {}
    for link, com in derived.items():
        given = spec.link_inertial(link if link == "trunk" else f"{side}_{link}")
        out[link] = tuple(float(v) for v in given.com_m) if given is not None else com
    return out


@dataclass(frozen=True)
class Shape:
    """A link's visual shape in its frame: ``kind`` "box" (size = full x, y, z extents), "cylinder"
    (size = radius, length; axis z) or "sphere" (size = radius,), centred at ``centre_m``."""

    kind: str
    size_m: tuple
    centre_m: tuple


#: Radius of the small connector links' spheres (hip yaw and ankle links), m.
CONNECTOR_RADIUS_M = 0.03


def link_shapes(spec: BodySpec) -> dict[str, Shape]:
    """Visual shape of each link (``trunk`` and the LEG_LINKS names that have one), as written in the URDF."""
    lt, ls = spec.thigh_length_m, spec.shank_length_m
    fl, fw, h = spec.foot_length_m, spec.foot_width_m, spec.ankle_height_m
    tl, r = spec.toe_length_m, spec.sphere_radius_m
    d, w, lt_trunk = spec.trunk_depth_m, spec.hip_width_m, spec.trunk_length_m
    return {
        "trunk": Shape("box", (d, w, lt_trunk), (0, 0, lt_trunk / 2)),
        "hip_yaw_link": Shape("sphere", (CONNECTOR_RADIUS_M,), (0, 0, 0)),
        "thigh": Shape("cylinder", (spec.thigh_radius_m, lt), (0, 0, -lt / 2)),
        "shank": Shape("cylinder", (spec.shank_radius_m, ls), (0, 0, -ls / 2)),
        "ankle_link": Shape("sphere", (CONNECTOR_RADIUS_M,), (0, 0, 0)),
        "foot": Shape("box", (fl, fw, h), (fl / 2 - spec.heel_behind_ankle_m, 0.0, -h / 2)),
        "toe_link": Shape("box", (tl, fw, 2 * r), (tl / 2, 0.0, 0.0)),
    }


@dataclass(frozen=True)
class SphereSite:
    """Where a contact sphere sits: its link, the link that carries it and its centre there.

    Attributes
    ----------
    side : "l" or "r"; name : the sphere's name in the spec (e.g. "heel").
    link : its URDF link (``l_sphere_heel``); parent : ``<side>_foot`` or ``<side>_toe_link``.
    offset_m : (3,) its centre in the parent link frame, m.
    radius_m : m; switch : "heel", "met1", "met5" or ""; on_toe : carried by the toe link.
    """

    side: str
    name: str
    link: str
    parent: str
    offset_m: tuple
    radius_m: float
    switch: str
    on_toe: bool

    @property
    def heel(self) -> bool:
        """The heel sphere (the "heel" switch): its contact is the heel's (``ContactModel.heel_stiffness_n_m``)."""
        return self.switch == "heel"


def sphere_sites(spec: BodySpec, side: str | None = None) -> tuple[SphereSite, ...]:
    """The contact spheres' sites, both sides (left's spheres then right's, each in ``spec.spheres``
    order: the simulator's sphere columns) or one ``side``."""
    zc, r = spec.sphere_center_z_m, spec.sphere_radius_m
    heel_r = heel_radius_m(spec)
    out = []
    for s in (SIDES if side is None else (side,)):
        medial = medial_sign(s)
        for sp in spec.spheres:
            radius = heel_r if sp.switch == "heel" and not sp.on_toe else r
            out.append(SphereSite(
                side=s, name=sp.name, link=sphere_link_name(s, sp.name),
                parent=f"{s}_toe_link" if sp.on_toe else f"{s}_foot",
                offset_m=(sp.x_m, medial * sp.medial_m, 0.0 if sp.on_toe else zc + radius - r),
                radius_m=radius, switch=sp.switch, on_toe=sp.on_toe))
    return tuple(out)


def heel_radius_m(spec: BodySpec) -> float:
    """The heel sphere's radius (``spec.heel_radius_m``, or the spheres' when None), m."""
    return spec.sphere_radius_m if spec.heel_radius_m is None else float(spec.heel_radius_m)


def lumped_link_inertials(spec: BodySpec, side: str) -> tuple[np.ndarray, np.ndarray]:
    """Masses (7,) kg and CoMs (7, 3) m in each LEG_LINKS frame, each sphere's mass lumped into its parent.

    What the URDF's links and their fixed sphere links weigh together (the simulator and
    the hand-written whole-body CoM count them so).
    """
    legs = spec.legs()[side]
    masses = [legs.hip_yaw_link, legs.hip_roll_link, legs.thigh, legs.shank, legs.ankle_link, legs.foot, legs.toe]
    com = link_coms_m(spec, side)
    coms = [np.array(com[k], float) for k in LEG_LINKS]
    for site in sphere_sites(spec, side):
        k = 6 if site.on_toe else 5
        xyz = np.array(site.offset_m)
        coms[k] = (masses[k] * coms[k] + SPHERE_MASS_KG * xyz) / (masses[k] + SPHERE_MASS_KG)
        masses[k] += SPHERE_MASS_KG
    return np.array(masses), np.array(coms)


@dataclass(frozen=True)
class SoleLandmarks:
    """Points of the sole along the foot (x forward of the ankle centre, foot frame), m.

    heel_x_m : the heel sphere (the heel's back end without one).
    met_x_m : mean of the metatarsal-head spheres (the toe joint without them).
    toe_joint_x_m : the toe joint; tip_x_m : the toe tip (toe joint + toe length).
    toe_lever_m : mean toe-sphere x forward of the toe joint (half the toe without them).
    center_z_m : the foot spheres' centres below the ankle centre (negative).
    n_foot, n_toe : contact spheres on the foot and on the toe link.
    heel_radius_m : the heel sphere's radius (its centre ``heel_radius_m − r`` above ``center_z_m``).
    """

    heel_x_m: float
    met_x_m: float
    toe_joint_x_m: float
    tip_x_m: float
    toe_lever_m: float
    center_z_m: float
    n_foot: int
    n_toe: int
    heel_radius_m: float


def sole_landmarks(spec: BodySpec) -> SoleLandmarks:
    """The :class:`SoleLandmarks` of ``spec``'s foot."""
    heel = next((s for s in spec.spheres if s.switch == "heel"), None)
    toe_spheres = [s for s in spec.spheres if s.on_toe]
    met = [s.x_m for s in spec.spheres if s.switch in ("met1", "met5")]
    return SoleLandmarks(
        heel_x_m=heel.x_m if heel is not None else -spec.heel_behind_ankle_m,
        met_x_m=float(np.mean(met)) if met else spec.toe_joint_x_m,
        toe_joint_x_m=spec.toe_joint_x_m,
        tip_x_m=spec.toe_joint_x_m + spec.toe_length_m,
        toe_lever_m=float(np.mean([s.x_m for s in toe_spheres])) if toe_spheres else spec.toe_length_m / 2,
        center_z_m=spec.sphere_center_z_m,
        n_foot=len(spec.spheres) - len(toe_spheres), n_toe=len(toe_spheres),
        heel_radius_m=heel_radius_m(spec) if heel is not None else spec.sphere_radius_m,
    )


__all__ = ["BODY_LINKS", "CONNECTOR_RADIUS_M", "JOINT_CHILD_LINK", "LEG_LINKS", "SPHERE_MASS_KG", "Shape",
           "SoleLandmarks", "SphereSite",
           "heel_radius_m", "joint_origins_m", "link_coms_m", "link_shapes", "lumped_link_inertials", "medial_sign",
           "sole_landmarks", "sphere_link_name", "sphere_sites"]
