"""SimLog: the columnar record of a simulation, one row per control step.

It is filled by :mod:`gaitlab.sim.simulator` (the only module that talks to PyBullet) into
preallocated arrays, and read by the pure analysis functions, the recorder and the
figures. Tests build synthetic SimLogs with :meth:`SimLog.empty`.

Shapes: ``N`` steps, ``J`` = 14 joints (:data:`gaitlab.model.ALL_JOINTS` order, the
12 actuated first), ``A`` = 12 actuated joints, ``L`` links (index 0 is the trunk),
``S`` contact spheres. Frames: world unless the name says otherwise. Quaternions
are x, y, z, w (PyBullet order). Units: SI, radians.

Precision: :meth:`SimLog.empty` keeps the spheres' centres (``sphere_center_in_world_m``, 3 of the
9 numbers per sphere per step) as float32: a relative rounding of at most 6e-8, under 1 µm on a
centre 15 m down a walk. They are derived after the loop (:func:`derive_sphere_columns`, which sets
the free spheres' contact points from its own float64 centres) and read only by the recording (float32
in rerun anyway), the figures and the fault tests. Everything else stays float64: what the loop reads
back (the feedback and fault checks: joint state, link states, the spheres' normal forces), what the
analysis differentiates (link velocities: momentum rates), the contact points (slip sums their
step-to-step differences: float32 moved it by 2e-5) and the friction forces (float32 moved validate's
ground-force leaves by 1e-7). A 60 s replay's log is 208 MB instead of 219 MB.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from gaitlab.constants import STANDARD_GRAVITY_M_S2
from gaitlab.errors import InputError


@dataclass
class SimLog:
    """Columns of one run. All per-step arrays have ``N`` rows; ``n_filled`` are valid.

    Static description
    ------------------
    dt_s : control (and physics) step in s.
    joint_names : (J,) the 14 revolute joints, actuated first then toes.
    link_names : (L,) the 15 body links (trunk first, then each leg's 7 links); the rig carriage
        and the sphere links are not listed (each sphere's 1 g is added to its parent's mass).
    link_mass_kg : (L,) masses in kg.
    link_inertia_diag_kg_m2 : (L, 3) principal inertia in each link's inertial frame.
    sphere_names : (S,) sphere link names, e.g. ``l_sphere_heel``.
    sphere_side : (S,) "l" or "r".
    sphere_switch : (S,) "heel", "met1", "met5" or "" for non-switch spheres.
    sphere_radius_m : contact-sphere radius.
    rig : True when the trunk hangs on the x/y/z rig.
    sphere_on_toe : (S,) bool, True for the spheres carried by the toe link; None when the
        writer did not set it: then :meth:`toe_sphere_mask` reads it from the sphere names
        and the default layout (:data:`gaitlab.model.body.DEFAULT_SPHERES`).
    gravity_m_s2 : the simulation's gravity g, m/s² (body weight = ``total_mass_kg * g``).

    Per-step columns
    ----------------
    time_s : (N,) simulated time.
    q_rad, qd_rad_s, torque_nm : (N, J) joint position, velocity and applied torque.
    q_target_rad, qd_target_rad_s : (N, A) targets of the 12 actuated joints.
    link_com_position_in_world_m : (N, L, 3) CoM of every link.
    link_com_velocity_in_world_m_s : (N, L, 3) CoM velocity of every link.
    link_frame_position_in_world_m : (N, L, 3) origin of each link frame (its proximal joint).
    link_orientation_xyzw : (N, L, 4) orientation of each link (inertial and link frames are
        parallel in gaitlab's URDFs).
    link_angular_velocity_in_world_rad_s : (N, L, 3).
    sphere_normal_force_n : (N, S) normal force of the ground on each sphere (0 when free).
    sphere_contact_position_in_world_m : (N, S, 3) contact point on the ground (force-weighted
        mean of the sphere's points; the sphere centre's ground projection when free).
    sphere_center_in_world_m : (N, S, 3) centre of each sphere.
    sphere_friction_force_n : (N, S, 2) lateral friction forces (x, y) on each sphere.
    rig_force_n, rig_moment_nm : (N, 3) wrench the rig applies to the trunk (zero when free),
        moment about the trunk origin, in world axes (the rig holds the trunk upright).
    """

    dt_s: float
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    link_mass_kg: np.ndarray
    link_inertia_diag_kg_m2: np.ndarray
    sphere_names: tuple[str, ...]
    sphere_side: np.ndarray
    sphere_switch: np.ndarray
    sphere_radius_m: float
    rig: bool
    time_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    torque_nm: np.ndarray
    q_target_rad: np.ndarray
    qd_target_rad_s: np.ndarray
    link_com_position_in_world_m: np.ndarray
    link_com_velocity_in_world_m_s: np.ndarray
    link_frame_position_in_world_m: np.ndarray
    link_orientation_xyzw: np.ndarray
    link_angular_velocity_in_world_rad_s: np.ndarray
    sphere_normal_force_n: np.ndarray
    sphere_contact_position_in_world_m: np.ndarray
    sphere_center_in_world_m: np.ndarray
    sphere_friction_force_n: np.ndarray
    rig_force_n: np.ndarray
    rig_moment_nm: np.ndarray
    n_filled: int = 0
    meta: dict = field(default_factory=dict)
    sphere_on_toe: np.ndarray | None = None
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2

    STATIC = ("dt_s", "joint_names", "link_names", "link_mass_kg", "link_inertia_diag_kg_m2",
              "sphere_names", "sphere_side", "sphere_switch", "sphere_radius_m", "rig", "n_filled", "meta",
              "sphere_on_toe", "gravity_m_s2")

    @classmethod
    def empty(cls, n_steps: int, dt_s: float, joint_names, link_names, link_mass_kg,
              link_inertia_diag_kg_m2, sphere_names, sphere_side, sphere_switch,
              sphere_radius_m: float, rig: bool, n_actuated: int = 12, sphere_on_toe=None,
              gravity_m_s2: float = STANDARD_GRAVITY_M_S2) -> "SimLog":
        """Preallocate a log for ``n_steps`` rows (zeros; orientations identity)."""
        n, j, l_, s = n_steps, len(joint_names), len(link_names), len(sphere_names)
        z = lambda *shape: np.zeros(shape)  # noqa: E731
        z32 = lambda *shape: np.zeros(shape, np.float32)  # noqa: E731  (module doc, "Precision")
        quat = lambda *shape: np.tile(np.array([0.0, 0.0, 0.0, 1.0]), shape + (1,))  # noqa: E731
        return cls(
            dt_s=float(dt_s), joint_names=tuple(joint_names), link_names=tuple(link_names),
            link_mass_kg=np.asarray(link_mass_kg, float),
            link_inertia_diag_kg_m2=np.asarray(link_inertia_diag_kg_m2, float).reshape(l_, 3),
            sphere_names=tuple(sphere_names), sphere_side=np.asarray(sphere_side),
            sphere_switch=np.asarray(sphere_switch), sphere_radius_m=float(sphere_radius_m), rig=bool(rig),
            time_s=z(n), q_rad=z(n, j), qd_rad_s=z(n, j), torque_nm=z(n, j),
            q_target_rad=z(n, n_actuated), qd_target_rad_s=z(n, n_actuated),
            link_com_position_in_world_m=z(n, l_, 3), link_com_velocity_in_world_m_s=z(n, l_, 3),
            link_frame_position_in_world_m=z(n, l_, 3),
            link_orientation_xyzw=quat(n, l_), link_angular_velocity_in_world_rad_s=z(n, l_, 3),
            sphere_normal_force_n=z(n, s), sphere_contact_position_in_world_m=z(n, s, 3),
            sphere_center_in_world_m=z32(n, s, 3), sphere_friction_force_n=z(n, s, 2),
            rig_force_n=z(n, 3), rig_moment_nm=z(n, 3),
            sphere_on_toe=None if sphere_on_toe is None else np.asarray(sphere_on_toe, bool),
            gravity_m_s2=float(gravity_m_s2),
        )

    def column_names(self) -> list[str]:
        """Names of the per-step array fields."""
        return [f.name for f in fields(self) if f.name not in self.STATIC]

    def truncated(self, n: int | None = None) -> "SimLog":
        """A view of the first ``n`` rows (default: the filled rows)."""
        n = self.n_filled if n is None else n
        kwargs = {f.name: getattr(self, f.name) for f in fields(self)}
        for name in self.column_names():
            kwargs[name] = kwargs[name][:n]
        kwargs["n_filled"] = n
        return SimLog(**kwargs)

    @property
    def total_mass_kg(self) -> float:
        return float(np.sum(self.link_mass_kg))

    @property
    def body_weight_n(self) -> float:
        """Body weight ``total_mass_kg * gravity_m_s2``, N."""
        return self.total_mass_kg * self.gravity_m_s2

    def toe_sphere_mask(self) -> np.ndarray:
        """Boolean (S,) mask of the spheres on the toe links.

        ``sphere_on_toe`` when it is set; otherwise each sphere name is matched to the
        default layout's link names (``<side>_sphere_<name>``, :data:`DEFAULT_SPHERES`).

        Raises
        ------
        InputError : a sphere name that is not in the default layout and no ``sphere_on_toe``.
        """
        if self.sphere_on_toe is not None:
            on_toe = np.asarray(self.sphere_on_toe, bool)
            if on_toe.shape != (len(self.sphere_names),):
                raise InputError(f"SimLog.sphere_on_toe has shape {on_toe.shape}: give one bool per sphere "
                                 f"({len(self.sphere_names)})")
            return on_toe
        from gaitlab.model.body import BodySpec
        from gaitlab.model.geometry import sphere_sites
        layout = {site.link: site.on_toe for site in sphere_sites(BodySpec(name="default layout"))}
        unknown = [n for n in self.sphere_names if n not in layout]
        if unknown:
            raise InputError(f"SimLog: sphere {unknown[0]!r} is not in the default layout; set "
                             f"SimLog.sphere_on_toe (True for the toe-link spheres)")
        return np.array([layout[n] for n in self.sphere_names], bool)

    def sphere_mask(self, side: str, switch: str | None = None) -> np.ndarray:
        """Boolean (S,) mask of one foot's spheres, optionally only one switch."""
        mask = self.sphere_side == side
        if switch is not None:
            mask &= self.sphere_switch == switch
        return mask

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)


def derive_sphere_columns(log: SimLog, parent_columns, offsets_m: np.ndarray,
                          trunk_com_in_trunk_m: np.ndarray | None = None, chunk: int = 4096,
                          radii_m=None) -> None:
    """Columns derived after a run's loop: base link frame, sphere centres, free-sphere points.

    ``parent_columns`` (S,): each sphere's parent link column in the log; ``offsets_m`` (S, 3):
    its centre in that link's frame (:func:`gaitlab.model.geometry.sphere_sites`), m.
    ``trunk_com_in_trunk_m`` (3,): given when the trunk's link frame was not read (a free base
    reports its CoM frame): the frame is then the CoM less this offset. Sets
    ``meta["max_penetration_m"]``, the deepest sphere bottom below the ground, m. Done in chunks of
    ``chunk`` rows so long runs need no large temporaries. Rows whose state is not finite (a
    diverged last step) get NaN. ``radii_m`` (S,): each sphere's radius (a rounded heel's may be larger),
    m; None: ``log.sphere_radius_m`` for all.
    """
    from scipy.spatial.transform import Rotation
    cols = np.array(parent_columns)
    deepest = -np.inf
    h = None if trunk_com_in_trunk_m is None else np.asarray(trunk_com_in_trunk_m, float)
    for a in range(0, log.n_filled, chunk):
        b = min(a + chunk, log.n_filled)
        n, s = b - a, len(cols)
        quats = log.link_orientation_xyzw[a:b]
        good = np.all(np.isfinite(quats), axis=-1) & (np.linalg.norm(np.nan_to_num(quats), axis=-1) > 0.5)
        if h is not None:
            frame = np.full((n, 3), np.nan)
            ok = good[:, 0]
            frame[ok] = log.link_com_position_in_world_m[a:b, 0][ok] - Rotation.from_quat(quats[ok, 0]).apply(h) \
                if ok.any() else frame[ok]
            log.link_frame_position_in_world_m[a:b, 0] = frame
        parent_ok = good[:, cols]  # (n, s)
        offsets = np.broadcast_to(np.asarray(offsets_m, float), (n, s, 3))
        centres = np.full((n, s, 3), np.nan)
        if parent_ok.any():
            centres[parent_ok] = Rotation.from_quat(quats[:, cols][parent_ok]).apply(offsets[parent_ok])
        centres += log.link_frame_position_in_world_m[a:b][:, cols]
        log.sphere_center_in_world_m[a:b] = centres
        free = log.sphere_normal_force_n[a:b] <= 0
        contact = log.sphere_contact_position_in_world_m[a:b]
        contact[free] = centres[free]
        contact[free, 2] = 0.0  # a free sphere's point: its centre's ground projection
        depth = (log.sphere_radius_m if radii_m is None else np.asarray(radii_m, float)) - centres[..., 2]
        if np.isfinite(depth).any():
            deepest = max(deepest, float(np.nanmax(depth)))
    log.meta["max_penetration_m"] = deepest if np.isfinite(deepest) else 0.0
