"""Wilson's rigid-body model from its URDF, through pinocchio: CoM, frames, inverse dynamics.

The generated URDF is the source of truth for the body; this module loads it with
pinocchio (the field's rigid-body library: recursive Newton–Euler, Jacobians, centre of
mass) and is the only module that imports pinocchio. Everything here works on whole
trajectories before a simulation starts (the servo's feed-forward, the retarget's
checks); nothing here runs inside the simulation loop.

Two variants, as in :mod:`gaitlab.model.urdf`:

- ``rig=True``: the trunk hangs on the rig's three prismatic joints (x, y, z); the
  configuration is ``[rig_x, rig_y, rig_z, joints...]`` and the rig joints' generalised
  forces are the forces the rig must supply (zero for a dynamically consistent motion).
- ``rig=False``: a free-flyer trunk; configuration ``[x, y, z, qx, qy, qz, qw, joints...]``
  (pinocchio's order; position of the trunk frame = pelvis centre), velocity
  ``[v, ω]`` of the trunk frame in its own axes.

Joint values are passed in gaitlab's order (:data:`gaitlab.model.ALL_JOINTS`: the 12
actuated joints, then the two toes) and mapped to pinocchio's order by name.
Units: m, kg, s, rad, N, N·m.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitlab.errors import InputError
from gaitlab.model.body import ACTUATED_JOINTS, ALL_JOINTS
from gaitlab.model.urdf import RIG_CARRIAGE_MASS_KG, RIG_JOINTS


def _pin():
    import pinocchio
    return pinocchio


@dataclass(frozen=True)
class ContactForce:
    """A force the ground applies to one link along a trajectory (world frame).

    Attributes
    ----------
    link : URDF link name that receives it (e.g. ``l_foot``, ``l_toe_link``).
    point_in_world_m : (N, 3) where it acts, m.
    force_in_world_n : (N, 3) the force, N.
    """

    link: str
    point_in_world_m: np.ndarray
    force_in_world_n: np.ndarray
    #: (N, 3) a couple the ground adds (e.g. the friction's free moment about the vertical), N·m; None: none
    moment_in_world_nm: np.ndarray | None = None


class BodyModel:
    """Wilson's URDF as a pinocchio model.

    Parameters
    ----------
    urdf_path : the URDF written by :func:`gaitlab.model.write_urdf`.
    rig : True for the rig variant (trunk on x/y/z prismatic joints), False for the
        free-floating one.
    """

    def __init__(self, urdf_path: str | Path, *, rig: bool):
        pin = _pin()
        path = Path(urdf_path)
        if not path.is_file():
            raise InputError(f"URDF {path} not found: run `make urdf` to generate it")
        self.rig = bool(rig)
        self.model = (pin.buildModelFromUrdf(str(path)) if rig
                      else pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()))
        self.data = self.model.createData()
        names = list(self.model.names)
        missing = [j for j in ALL_JOINTS + (RIG_JOINTS if rig else ()) if j not in names]
        if missing:
            raise InputError(f"URDF {path} does not match the body spec (missing joints {missing}): run `make urdf`")
        self._qi = np.array([self.model.joints[names.index(j)].idx_q for j in ALL_JOINTS])
        self._vi = np.array([self.model.joints[names.index(j)].idx_v for j in ALL_JOINTS])
        self.actuated_v_index = self._vi[: len(ACTUATED_JOINTS)]
        self._base_v = (np.array([self.model.joints[names.index(j)].idx_v for j in RIG_JOINTS]) if rig
                        else np.arange(6))
        self._joint_of_link = {}
        for frame in self.model.frames:
            self._joint_of_link[frame.name] = frame.parentJoint
        self.mass_kg = float(sum(self.model.inertias[i].mass for i in range(1, self.model.njoints)))
        # The rig's carriage links are not the body (their mass is merged into the rig joints' bodies).
        self._carriages = [self._frame_id(f"{j}_link") for j in RIG_JOINTS] if rig else []
        self.body_mass_kg = self.mass_kg - RIG_CARRIAGE_MASS_KG * len(self._carriages)

    # ---------------------------------------------------------------- vectors
    def configuration(self, q_joints_rad: np.ndarray, position_trunk_in_world_m: np.ndarray) -> np.ndarray:
        """(N, nq) pinocchio configurations, trunk upright.

        ``q_joints_rad`` is (N, 14) in ALL_JOINTS order or (N, 12) (toes then 0);
        ``position_trunk_in_world_m`` (N, 3) is the trunk frame origin (pelvis centre).
        """
        q = np.atleast_2d(np.asarray(q_joints_rad, float))
        n = len(q)
        out = np.zeros((n, self.model.nq))
        out[:, self._qi[: q.shape[1]]] = q
        p = np.broadcast_to(np.asarray(position_trunk_in_world_m, float), (n, 3))
        if self.rig:
            out[:, self._rig_q()] = p
        else:
            out[:, :3] = p
            out[:, 6] = 1.0  # identity quaternion (x, y, z, w)
        return out

    def velocity(self, qd_joints_rad_s: np.ndarray, velocity_trunk_in_world_m_s: np.ndarray) -> np.ndarray:
        """(N, nv) generalised velocities (or accelerations), trunk upright and not rotating."""
        qd = np.atleast_2d(np.asarray(qd_joints_rad_s, float))
        n = len(qd)
        out = np.zeros((n, self.model.nv))
        out[:, self._vi[: qd.shape[1]]] = qd
        out[:, self._base_v[:3]] = np.broadcast_to(np.asarray(velocity_trunk_in_world_m_s, float), (n, 3))
        return out

    def _rig_q(self) -> np.ndarray:
        names = list(self.model.names)
        return np.array([self.model.joints[names.index(j)].idx_q for j in RIG_JOINTS])

    # ------------------------------------------------------------- kinematics
    def com_in_world_m(self, configurations: np.ndarray) -> np.ndarray:
        """(N, 3) whole-body CoM (the rig's carriages excluded), m."""
        pin = _pin()
        m, d = self.model, self.data
        out = np.empty((len(configurations), 3))
        for k, q in enumerate(configurations):
            pin.centerOfMass(m, d, q, False)
            if self._carriages:  # carriage CoMs sit at their link frames
                pin.updateFramePlacements(m, d)
                c = d.com[0] * self.mass_kg
                for f in self._carriages:
                    c = c - RIG_CARRIAGE_MASS_KG * d.oMf[f].translation
                out[k] = c / self.body_mass_kg
            else:
                out[k] = d.com[0]
        return out

    def link_positions_in_world_m(self, configurations: np.ndarray, links: tuple[str, ...],
                                  offsets_m: np.ndarray | None = None) -> np.ndarray:
        """(N, L, 3) world position of points fixed in links (their frame origins by default), m.

        ``offsets_m`` (L, 3): the points in each link's frame.
        """
        pin = _pin()
        m, d = self.model, self.data
        ids = [self._frame_id(link) for link in links]
        offsets = np.zeros((len(links), 3)) if offsets_m is None else np.asarray(offsets_m, float)
        out = np.empty((len(configurations), len(links), 3))
        for k, q in enumerate(configurations):
            pin.framesForwardKinematics(m, d, q)
            for i, f in enumerate(ids):
                placement = d.oMf[f]
                out[k, i] = placement.translation + placement.rotation @ offsets[i]
        return out

    def link_poses_in_world(self, q_actuated_rad: np.ndarray, trunk_origin_in_world_m=(0.0, 0.0, 1.0),
                            links: tuple[str, ...] = ("l_foot", "r_foot")) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Link frame poses, trunk upright: the FK oracle the closed-form IK is checked against.

        ``q_actuated_rad`` (12,) or (M, 12) in ACTUATED_JOINTS order (toes 0) or (…, 14) with the
        toes; ``trunk_origin_in_world_m`` (3,) or (M, 3), the pelvis centre. Returns
        ``{link: (position_in_world_m (…, 3), orientation_xyzw (…, 4))}`` with the input's leading
        shape (a quaternion's sign: w ≥ 0).
        """
        from scipy.spatial.transform import Rotation
        pin = _pin()
        q = np.asarray(q_actuated_rad, float)
        single = q.ndim == 1
        q = np.atleast_2d(q)
        configurations = self.configuration(q, np.broadcast_to(np.asarray(trunk_origin_in_world_m, float),
                                                                (len(q), 3)))
        m, d = self.model, self.data
        ids = [self._frame_id(link) for link in links]
        positions = np.empty((len(links), len(q), 3))
        rotations = np.empty((len(links), len(q), 3, 3))
        for k, c in enumerate(configurations):
            pin.framesForwardKinematics(m, d, c)
            for i, f in enumerate(ids):
                positions[i, k] = d.oMf[f].translation
                rotations[i, k] = d.oMf[f].rotation
        out = {}
        for i, link in enumerate(links):
            quat = Rotation.from_matrix(rotations[i]).as_quat()
            quat[quat[:, 3] < 0] *= -1.0
            out[link] = (positions[i][0], quat[0]) if single else (positions[i], quat)
        return out

    def _frame_id(self, link: str) -> int:
        if not self.model.existFrame(link):
            raise InputError(f"no link {link!r} in the model")
        return self.model.getFrameId(link)

    def point_jacobians(self, configurations: np.ndarray, links: tuple[str, ...],
                        points_in_world_m: np.ndarray | None = None) -> np.ndarray:
        """(N, L, 3, 14) linear Jacobians of points fixed in links w.r.t. the 14 joints (world axes), m/rad.

        ``points_in_world_m`` (N, L, 3): where each point is at each sample (default: the link
        frame origins). Columns in ALL_JOINTS order; the trunk's own degrees of freedom are
        left out, so for a foot it is the point's motion relative to the (upright, fixed) trunk.
        """
        return self.spatial_jacobians(configurations, links, points_in_world_m)[:, :, :3]

    def spatial_jacobians(self, configurations: np.ndarray, links: tuple[str, ...],
                          points_in_world_m: np.ndarray | None = None) -> np.ndarray:
        """(N, L, 6, 14) Jacobians of points fixed in links w.r.t. the 14 joints: rows linear velocity
        of the point (m/rad) then angular velocity of the link (rad/rad), world axes.

        As :meth:`point_jacobians` (trunk's own degrees of freedom left out), with the link's
        angular velocity: ``τ = −Jᵀ (f, m)`` holds a ground force ``f`` at the point and a couple
        ``m`` on the link against a fixed trunk. ``points_in_world_m`` None: the link frame origins.
        """
        pin = _pin()
        m, d = self.model, self.data
        ids = [self._frame_id(link) for link in links]
        out = np.empty((len(configurations), len(links), 6, len(ALL_JOINTS)))
        for k, q in enumerate(configurations):
            pin.computeJointJacobians(m, d, q)
            pin.updateFramePlacements(m, d)
            for i, f in enumerate(ids):
                jac = pin.getFrameJacobian(m, d, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, self._vi]
                out[k, i] = jac
                if points_in_world_m is not None:  # v_p = v_o + ω × (p − o)
                    r = points_in_world_m[k, i] - d.oMf[f].translation
                    out[k, i, :3] -= np.cross(r[:, None], jac[3:], axis=0)
        return out

    # ---------------------------------------------------------------- dynamics
    def inverse_dynamics(self, configurations: np.ndarray, velocities: np.ndarray, accelerations: np.ndarray,
                         contacts: tuple[ContactForce, ...] = ()) -> np.ndarray:
        """(N, nv) generalised forces of a motion under the given ground forces (RNEA).

        τ = M(q) q̈ + h(q, q̇) − Σ J_c(q)ᵀ F_c: the joint torques (and, on the rig, the rig
        joints' forces; on the free model, the trunk's residual wrench) that make the body
        move as given while the ground pushes with ``contacts``.
        """
        pin = _pin()
        m, d = self.model, self.data
        n = len(configurations)
        out = np.empty((n, m.nv))
        joints = [m.frames[self._frame_id(c.link)].parentJoint for c in contacts]
        fext = pin.StdVec_Force()
        for _ in range(m.njoints):
            fext.append(pin.Force.Zero())
        for k in range(n):
            q = configurations[k]
            if contacts:
                pin.forwardKinematics(m, d, q)
                for i in range(m.njoints):
                    fext[i] = pin.Force.Zero()
                for c, j in zip(contacts, joints):
                    placement = d.oMi[j]
                    f_world = c.force_in_world_n[k]
                    r = c.point_in_world_m[k] - placement.translation
                    rt = placement.rotation.T
                    moment = np.cross(r, f_world)
                    if c.moment_in_world_nm is not None:
                        moment = moment + c.moment_in_world_nm[k]
                    fext[j] = fext[j] + pin.Force(rt @ f_world, rt @ moment)
                out[k] = pin.rnea(m, d, q, velocities[k], accelerations[k], fext)
            else:
                out[k] = pin.rnea(m, d, q, velocities[k], accelerations[k])
        return out

    def joint_torques(self, generalized_forces: np.ndarray) -> np.ndarray:
        """(N, 12) the actuated joints' part of :meth:`inverse_dynamics` (ACTUATED_JOINTS order)."""
        return np.asarray(generalized_forces)[:, self.actuated_v_index]

    def toe_torques(self, generalized_forces: np.ndarray) -> np.ndarray:
        """(N, 2) the toes' part of :meth:`inverse_dynamics` (l, r)."""
        return np.asarray(generalized_forces)[:, self._vi[len(ACTUATED_JOINTS):]]

    def base_forces(self, generalized_forces: np.ndarray) -> np.ndarray:
        """(N, 3) rig joints' forces (rig), or (N, 6) the trunk's residual wrench (free model)."""
        return np.asarray(generalized_forces)[:, self._base_v]


__all__ = ["BodyModel", "ContactForce"]
