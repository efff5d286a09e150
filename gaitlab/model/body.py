"""Body specification of the Wilson biped: segment lengths, masses, joints, contact spheres.

Frames and conventions (see docs/design.md): world x forward, y left, z up. In the neutral
posture every link frame is parallel to the trunk frame. The trunk frame sits at the
pelvis centre (midpoint of the two hip centres). Hip axes intersect at the hip centre,
ankle axes at the ankle centre; the sole is ``ankle_height_m`` below the ankle centre.

Joint signs follow the clinical convention for both legs (axes mirrored left/right):
hip flexion +, hip adduction +, hip internal rotation +, knee flexion +, ankle
dorsiflexion +, ankle inversion +, toe dorsiflexion (toes up) +.

Units: metres, kilograms, radians (limits are stored in radians; the table below is
written in degrees for readability).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from gaitlab.errors import InputError

SIDES = ("l", "r")

#: Actuated joints of one leg, in chain order trunk -> foot.
LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")

#: The joints an exoskeleton frame holds at zero on both legs so each leg stays in its hip's
#: sagittal plane: experiment 3's default constraint set and the sagittal retarget's trigger.
SAGITTAL_LOCK = ("hip_roll", "hip_yaw", "ankle_roll")

#: The 12 actuated joints in the order every array in gaitlab uses.
ACTUATED_JOINTS = tuple(f"{s}_{j}" for s in SIDES for j in LEG_JOINTS)

#: Links of one leg in chain order (prefix ``<side>_``): the child link of each LEG_JOINTS entry, then the toe.
LEG_LINKS = ("hip_yaw_link", "hip_roll_link", "thigh", "shank", "ankle_link", "foot", "toe_link")

#: Links that may carry a :class:`LinkInertial` taken from a model: the trunk and ``<side>_<leg link>``.
INERTIAL_LINKS = ("trunk",) + tuple(f"{s}_{k}" for s in SIDES for k in LEG_LINKS)

#: The two passive toe joints.
TOE_JOINTS = ("l_toe", "r_toe")

#: All 14 revolute joints: actuated first, then the toes.
ALL_JOINTS = ACTUATED_JOINTS + TOE_JOINTS

#: Joint axis in the parent link frame for the LEFT leg (clinical sign convention).
#: The right leg mirrors the x and z axes (roll and yaw); pitch axes are shared.
LEFT_AXES = {
    "hip_yaw": (0.0, 0.0, -1.0),  # internal rotation turns the left toes toward -y
    "hip_roll": (-1.0, 0.0, 0.0),  # adduction moves the left foot toward -y
    "hip_pitch": (0.0, -1.0, 0.0),  # flexion moves the knee forward (+x)
    "knee": (0.0, 1.0, 0.0),  # flexion moves the foot backward (-x)
    "ankle_pitch": (0.0, -1.0, 0.0),  # dorsiflexion lifts the toes
    "ankle_roll": (-1.0, 0.0, 0.0),  # inversion turns the left sole toward the midline (-y)
    "toe": (0.0, -1.0, 0.0),  # dorsiflexion lifts the toe tip
}


def joint_axis(side: str, joint: str) -> tuple[float, float, float]:
    """Axis of ``joint`` ("hip_yaw", ..., "toe") on ``side`` ("l" or "r") in its parent frame."""
    x, y, z = LEFT_AXES[joint]
    if side == "r":
        return (-x, y, -z)
    return (x, y, z)


#: Ranges of motion in degrees, clinical signs: literature values (Kapandji; AAOS), except
#: ankle dorsiflexion, widened from the human ~30 deg to 50 deg: the thesis's flat-foot swing
#: (foot kept parallel to the ground, trunk upright) needs dorsiflexion = knee flexion - hip
#: flexion, about 45 deg in early swing at the LIPM's 0.70 m pelvis height.
JOINT_LIMITS_DEG = {
    "hip_yaw": (-45.0, 45.0),
    "hip_roll": (-45.0, 30.0),
    "hip_pitch": (-30.0, 120.0),
    "knee": (-5.0, 140.0),
    "ankle_pitch": (-50.0, 50.0),
    "ankle_roll": (-25.0, 35.0),
    "toe": (0.0, 90.0),
}


def joint_limits_rad(joint: str) -> tuple[float, float]:
    """(lower, upper) limit in radians of a joint name with or without its side prefix."""
    base = joint[2:] if joint[:2] in ("l_", "r_") else joint
    lo, hi = JOINT_LIMITS_DEG[base]
    return math.radians(lo), math.radians(hi)


@dataclass(frozen=True)
class LegMasses:
    """Segment masses of one leg in kg (thesis Table 2.3 names in comments)."""

    hip_yaw_link: float  # "hip yaw to roll"
    hip_roll_link: float  # "hip roll to pitch"
    thigh: float
    shank: float  # "leg"
    ankle_link: float  # "ankle" (between ankle pitch and roll)
    foot: float
    toe: float  # "tip"

    def total(self) -> float:
        return (self.hip_yaw_link + self.hip_roll_link + self.thigh + self.shank
                + self.ankle_link + self.foot + self.toe)


@dataclass(frozen=True)
class ContactSphere:
    """A contact sphere under a foot, in the frame of the link that carries it.

    ``x_m`` is forward of the ankle centre (foot spheres) or of the toe joint (toe
    spheres); ``medial_m`` is toward the body's midline (mirrored per side).
    ``switch`` names the foot switch it is ("heel", "met1", "met5") or is "".
    """

    name: str
    on_toe: bool
    x_m: float
    medial_m: float
    switch: str = ""


#: 8 spheres per foot: heel, 1st and 5th metatarsal heads are the foot switches;
#: three spheres sit on the toe link so the toe bears load at push-off.
DEFAULT_SPHERES = (
    ContactSphere("heel", False, -0.040, 0.000, "heel"),
    ContactSphere("mid_medial", False, 0.030, 0.030),
    ContactSphere("mid_lateral", False, 0.030, -0.035),
    ContactSphere("met1", False, 0.105, 0.035, "met1"),
    ContactSphere("met5", False, 0.095, -0.040, "met5"),
    ContactSphere("hallux", True, 0.035, 0.030),
    ContactSphere("toe_mid", True, 0.035, 0.000),
    ContactSphere("toe5", True, 0.030, -0.030),
)

SWITCHES = ("heel", "met1", "met5")


@dataclass(frozen=True)
class LinkInertial:
    """A link's CoM and inertia taken from a model instead of derived from its shape.

    ``com_m`` (3,) is the CoM in the link's frame (m); ``inertia_kg_m2`` the inertia tensor
    about the CoM in the link's axes as (ixx, iyy, izz, ixy, ixz, iyz), kg·m² (the URDF's
    order and sign convention: ixy = -∫xy dm). It must be positive definite and satisfy
    the triangle inequality of principal moments (a physical rigid body).
    """

    com_m: tuple[float, float, float]
    inertia_kg_m2: tuple[float, float, float, float, float, float]

    def __post_init__(self) -> None:
        if len(self.com_m) != 3 or len(self.inertia_kg_m2) != 6 or \
                not all(math.isfinite(v) for v in (*self.com_m, *self.inertia_kg_m2)):
            raise InputError(f"link inertial: com_m needs 3 and inertia_kg_m2 6 finite numbers, got "
                             f"{self.com_m!r}, {self.inertia_kg_m2!r}")
        principal = sorted(np.linalg.eigvalsh(np.array(self.tensor())).tolist())
        if principal[0] <= 0 or principal[0] + principal[1] < principal[2] * (1 - 1e-9):
            raise InputError(f"link inertial: inertia {self.inertia_kg_m2!r} kg·m² is not a rigid body's "
                             f"(principal moments {principal})")

    def tensor(self) -> tuple[tuple[float, float, float], ...]:
        """The 3×3 inertia tensor about the CoM (rows), kg·m²."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia_kg_m2
        return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))


@dataclass(frozen=True)
class BodySpec:
    """Everything needed to write Wilson's URDF. Lengths in m, masses in kg.

    ``trunk_com_height_m`` is the trunk's CoM above the pelvis centre; segment CoMs
    of thigh and shank sit ``*_com_fraction`` of their length below the proximal
    joint (Winter's tables). Inertias follow from the links' shapes
    (:mod:`gaitlab.model.urdf`).

    ``inertials`` overrides that derivation link by link with CoMs and inertia tensors taken
    from a model (:mod:`gaitlab.model.osim`): pairs (link name from :data:`INERTIAL_LINKS`,
    :class:`LinkInertial`); empty (the presets) keeps the derivation. A trunk inertial's CoM
    height must equal ``trunk_com_height_m``.

    ``heel_radius_m`` (None: ``sphere_radius_m``): the heel sphere's radius, a rounded heel; its
    bottom stays on the sole (its centre ``heel_radius_m − sphere_radius_m`` above the others'), so a
    foot pitched toes up by ``θ`` touches ``(R − r) sin θ`` further back and rolls its contact forward
    ``R`` per radian (docs/design.md, "A heel of its own").
    """

    name: str
    trunk_length_m: float = 0.90
    trunk_depth_m: float = 0.15
    hip_width_m: float = 0.20
    thigh_length_m: float = 0.40
    shank_length_m: float = 0.35
    ankle_height_m: float = 0.05
    foot_length_m: float = 0.17  # heel to toe joint
    toe_length_m: float = 0.05
    heel_behind_ankle_m: float = 0.05
    foot_width_m: float = 0.09
    sphere_radius_m: float = 0.01
    trunk_mass_kg: float = 80.0
    trunk_com_height_m: float = 0.216
    thigh_com_fraction: float = 0.433
    shank_com_fraction: float = 0.433
    thigh_radius_m: float = 0.06
    shank_radius_m: float = 0.045
    left: LegMasses = field(default_factory=lambda: WILSON_LEG)
    right: LegMasses = field(default_factory=lambda: WILSON_LEG)
    spheres: tuple[ContactSphere, ...] = DEFAULT_SPHERES
    heel_radius_m: float | None = None
    inertials: tuple[tuple[str, LinkInertial], ...] = ()

    def __post_init__(self) -> None:
        for name in ("trunk_length_m", "hip_width_m", "thigh_length_m", "shank_length_m",
                     "ankle_height_m", "foot_length_m", "toe_length_m", "foot_width_m",
                     "sphere_radius_m", "trunk_mass_kg", "trunk_depth_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"body spec {self.name!r}: {name} must be a positive number, got {value!r}")
        for side, legs in (("left", self.left), ("right", self.right)):
            for seg, value in vars(legs).items():
                if not (math.isfinite(value) and value > 0):
                    raise InputError(f"body spec {self.name!r}: {side} {seg} mass must be > 0 kg, got {value!r}")
        if self.sphere_radius_m >= self.ankle_height_m:
            raise InputError("body spec: sphere_radius_m must be smaller than ankle_height_m")
        heel = self.heel_radius_m
        if heel is not None and not (isinstance(heel, (int, float)) and math.isfinite(heel)
                                     and self.sphere_radius_m <= heel <= 1.0):
            raise InputError(f"body spec {self.name!r}: heel_radius_m must be None or a number from sphere_radius_m "
                             f"({self.sphere_radius_m:g} m) to 1 m, got {heel!r}")
        names = [name for name, _ in self.inertials]
        bad = [n for n in names if n not in INERTIAL_LINKS or names.count(n) > 1]
        if bad:
            raise InputError(f"body spec {self.name!r}: inertials name {bad[0]!r} twice or a link that is not "
                             f"one of {', '.join(INERTIAL_LINKS)}")
        trunk = self.link_inertial("trunk")
        if trunk is not None and abs(trunk.com_m[2] - self.trunk_com_height_m) > 1e-12:
            raise InputError(f"body spec {self.name!r}: the trunk inertial's CoM height {trunk.com_m[2]!r} m is not "
                             f"trunk_com_height_m {self.trunk_com_height_m!r} m")

    def link_inertial(self, link: str) -> LinkInertial | None:
        """The model-given inertial of ``link`` ("trunk", "l_thigh", ...), or None (derived from its shape)."""
        return next((value for name, value in self.inertials if name == link), None)

    @property
    def leg_length_m(self) -> float:
        """Hip centre to sole in the neutral posture."""
        return self.thigh_length_m + self.shank_length_m + self.ankle_height_m

    @property
    def toe_joint_x_m(self) -> float:
        """Toe joint forward of the ankle centre."""
        return self.foot_length_m - self.heel_behind_ankle_m

    @property
    def sphere_center_z_m(self) -> float:
        """Sphere centres below the ankle centre (negative: below)."""
        return -(self.ankle_height_m - self.sphere_radius_m)

    def total_mass_kg(self) -> float:
        return self.trunk_mass_kg + self.left.total() + self.right.total()

    def hip_y_m(self, side: str) -> float:
        """Lateral position of a hip centre in the trunk frame."""
        return self.hip_width_m / 2 if side == "l" else -self.hip_width_m / 2

    def legs(self) -> dict[str, LegMasses]:
        return {"l": self.left, "r": self.right}


#: Appendix masses (smiData.Solid(i).mass), symmetric: the left side's values on both legs.
WILSON_LEG = LegMasses(
    hip_yaw_link=0.140240991,
    hip_roll_link=0.0268915582,
    thigh=2.65323746,
    shank=1.42418451,
    ankle_link=0.229409362,
    foot=3.20589605,
    toe=0.711403419,
)

#: The appendix as printed: right foot (Solid 15) and right tip (Solid 12) overridden to 10 kg.
WILSON_APPENDIX_RIGHT_LEG = replace(WILSON_LEG, foot=10.0, toe=10.0)


# Winter (2009), Biomechanics and Motor Control of Human Movement, Table 4.1:
# segment mass / body mass and length / height (Drillis & Contini).
_WINTER_MASS = {"hat": 0.678, "thigh": 0.100, "shank": 0.0465, "foot": 0.0145}
_WINTER_LENGTH = {
    "thigh": 0.245, "shank": 0.246, "ankle_height": 0.039, "foot_length": 0.152,
    "foot_width": 0.055, "hip_width": 0.114, "trunk": 0.470, "hat_gt_gh": 0.288,
}
_HAT_COM_FROM_HIP = 0.626  # fraction of the trochanter-to-shoulder length


def anthropometric(height_m: float = 1.75, mass_kg: float = 75.0) -> BodySpec:
    """Wilson scaled to a subject from Winter's segment tables.

    Parameters
    ----------
    height_m
        Standing height in m (plausible range 1.0–2.3).
    mass_kg
        Body mass in kg (plausible range 20–250).
    """
    if not (math.isfinite(height_m) and 1.0 <= height_m <= 2.3):
        raise InputError(f"anthropometric preset: height_m must be within 1.0–2.3 m, got {height_m!r}")
    if not (math.isfinite(mass_kg) and 20.0 <= mass_kg <= 250.0):
        raise InputError(f"anthropometric preset: mass_kg must be within 20–250 kg, got {mass_kg!r}")
    foot_total = _WINTER_MASS["foot"] * mass_kg
    small = 0.001 * mass_kg  # hip connector links: a token mass so the chain is well posed
    leg = LegMasses(
        hip_yaw_link=small,
        hip_roll_link=small / 4,
        thigh=_WINTER_MASS["thigh"] * mass_kg - 1.25 * small,
        shank=_WINTER_MASS["shank"] * mass_kg,
        ankle_link=0.1 * foot_total,
        foot=0.7 * foot_total,
        toe=0.2 * foot_total,
    )
    foot_length = _WINTER_LENGTH["foot_length"] * height_m
    toe_length = 0.22 * foot_length
    scale = height_m / 1.75
    return BodySpec(
        name=f"anthropometric-{height_m:.2f}m-{mass_kg:.0f}kg",
        trunk_length_m=_WINTER_LENGTH["trunk"] * height_m,
        trunk_depth_m=0.15 * scale,
        hip_width_m=_WINTER_LENGTH["hip_width"] * height_m,
        thigh_length_m=_WINTER_LENGTH["thigh"] * height_m,
        shank_length_m=_WINTER_LENGTH["shank"] * height_m,
        ankle_height_m=_WINTER_LENGTH["ankle_height"] * height_m,
        foot_length_m=foot_length - toe_length,
        toe_length_m=toe_length,
        heel_behind_ankle_m=0.25 * foot_length,
        foot_width_m=_WINTER_LENGTH["foot_width"] * height_m,
        sphere_radius_m=0.01 * scale,
        trunk_mass_kg=_WINTER_MASS["hat"] * mass_kg,
        trunk_com_height_m=_HAT_COM_FROM_HIP * _WINTER_LENGTH["hat_gt_gh"] * height_m,
        thigh_radius_m=0.06 * scale,
        shank_radius_m=0.045 * scale,
        left=leg,
        right=leg,
        spheres=tuple(replace(s, x_m=s.x_m * scale, medial_m=s.medial_m * scale) for s in DEFAULT_SPHERES),
    )


PRESETS = ("wilson", "wilson-appendix", "anthropometric")


def preset(name: str, height_m: float = 1.75, mass_kg: float = 75.0) -> BodySpec:
    """Body specification by preset name (see :data:`PRESETS`)."""
    if name == "wilson":
        return BodySpec(name="wilson")
    if name == "wilson-appendix":
        return BodySpec(name="wilson-appendix", right=WILSON_APPENDIX_RIGHT_LEG)
    if name == "anthropometric":
        return anthropometric(height_m, mass_kg)
    raise InputError(f"unknown body preset {name!r}: choose one of {', '.join(PRESETS)}")
