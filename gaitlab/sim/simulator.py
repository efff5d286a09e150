"""Wilson in PyBullet: load it, step it under its joint servo, fill a SimLog (the PyBullet API itself:
:mod:`gaitlab.sim.engine`).

Two joint servos (``SimParams.servo``), both tracking position targets (docs/design.md, "The servo"):

- ``impedance`` (default): ``τ = τ_ff + Kp (q* − q) + Kd (q̇* − q̇)`` through ``TORQUE_CONTROL``,
  clamped at the torque limits; ``τ_ff`` computed before the loop (inverse dynamics of the plan,
  :mod:`gaitlab.motion.feedforward`), plus a feedback law (:mod:`gaitlab.sim.feedback`) on the
  state read after the previous step. The damping is explicit, so the gains are checked for
  stability at the control step against PyBullet's joint-space inertia.
- ``motor``: PyBullet's ``POSITION_CONTROL`` (the thesis's practically rigid joints).

Per control step: one ``setJointMotorControlArray`` (the toes' spring-damper included, its damping
implicit for the toe's small inertia), one ``stepSimulation``, one read of the joint, link and
contact states into preallocated SimLog rows. The logged torque is the torque applied.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np

from gaitlab.errors import InputError
from gaitlab.sim.feedback import Feedback
from gaitlab.model import ACTUATED_JOINTS, ALL_JOINTS, RIG_JOINTS, RIG_MOUNT_JOINT, SIDES, TOE_JOINTS, BodySpec
from gaitlab.model.geometry import BODY_LINKS, SPHERE_MASS_KG, link_coms_m, sphere_sites
from gaitlab.sim.params import (FaultLimits, Servo, SimParams, TrunkPush, check_faults, check_servo_stability,
                                torque_limits_nm)
from gaitlab.sim.profiling import timed_parts
from gaitlab.sim.engine import (StateLayout, configure_body, connect, inertia_about_axis_y, joint_space_inertia,
                                link_positions, masses_and_inertias, name_indices, pb, place_trunk, read_state,
                                set_joint_positions, set_velocities, trunk_com_position, trunk_origin)
from gaitlab.sim.simlog import SimLog, derive_sphere_columns


class Simulator:
    """Wilson in a PyBullet DIRECT world, free-floating or on the x/y/z rig.

    ``spec`` the body (geometry, spheres); ``urdf_path`` its URDF (``rig``: the rig variant);
    ``params`` SimParams; ``profile`` a dict for the profiling hook (:attr:`profile`).
    """

    #: Profiling hook (None: off). A dict, given to the constructor or set on the class (what ``gaitlab bench``
    #: does), makes :meth:`run` time each part of its loop into it (:func:`gaitlab.sim.profiling.timed_parts`).
    profile: dict | None = None

    def __init__(self, spec: BodySpec, urdf_path: Path, *, rig: bool, params: SimParams | None = None,
                 profile: dict | None = None):
        if profile is not None:
            self.profile = profile
        self.spec = spec
        self.rig = rig
        self._trunk_com_offset = np.array(link_coms_m(spec)["trunk"])  # the trunk CoM in the trunk frame, m
        self.params = params or SimParams()
        urdf_path = Path(urdf_path)
        if not urdf_path.is_file():
            raise InputError(f"URDF {urdf_path} not found: run `make urdf` to generate it")
        self._min_contact_distance_m = 0.0
        p = self.params
        self.client, self.plane = connect(p.gravity_m_s2, p.dt_s, p.solver_iterations, p.contact.friction)
        self.robot = pb.loadURDF(str(urdf_path), useFixedBase=rig, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                 physicsClientId=self.client)
        self._map_indices()
        self._configure()

    # ------------------------------------------------------------------ setup
    def _map_indices(self) -> None:
        joint_index, link_index = self.joint_index, self.link_index = name_indices(self.client, self.robot)
        missing = [j for j in ALL_JOINTS if j not in joint_index]
        if missing or (self.rig and not all(j in joint_index for j in RIG_JOINTS)):
            raise InputError(f"URDF does not match the body spec (missing joints {missing}); run `make urdf`")
        self.actuated = [joint_index[j] for j in ACTUATED_JOINTS]
        self.toes = [joint_index[j] for j in TOE_JOINTS]
        self.all_joints = self.actuated + self.toes
        self.body_links = [link_index[name] for name in BODY_LINKS]
        self.trunk_is_base = link_index["trunk"] == -1
        self._state_links = self.body_links[1:] if self.trunk_is_base else self.body_links
        self.sphere_sites = sphere_sites(self.spec)
        self.sphere_names = tuple(site.link for site in self.sphere_sites)
        self.sphere_links = [link_index[n] for n in self.sphere_names]
        self.sphere_column = {li: k for k, li in enumerate(self.sphere_links)}
        # Sphere centre offsets in their parent (foot or toe) frames, for post-hoc positions.
        self._sphere_parent_col = [BODY_LINKS.index(site.parent) for site in self.sphere_sites]
        self._sphere_offset = np.array([site.offset_m for site in self.sphere_sites])

    def _configure(self) -> None:
        c, p = self.client, self.params
        passive = self.toes + ([self.joint_index[j] for j in RIG_JOINTS] if self.rig else [])
        configure_body(c, self.robot, self.sphere_links, p.contact, passive, self.all_joints, self.body_links,
                       heel_links=[li for li, site in zip(self.sphere_links, self.sphere_sites) if site.heel])
        if self.rig:
            self.mount = self.joint_index[RIG_MOUNT_JOINT]
            pb.enableJointForceTorqueSensor(self.robot, self.mount, True, physicsClientId=c)
        # Masses as PyBullet has them; each sphere's mass is added to its parent link.
        masses, self.link_inertia = masses_and_inertias(c, self.robot, self.body_links)
        for col in self._sphere_parent_col:
            masses[col] += SPHERE_MASS_KG
        self.link_mass_kg = masses
        self.layout = StateLayout(
            c, self.robot, self.plane, tuple(self.actuated), tuple(self.all_joints), tuple(self._state_links),
            self.link_index["trunk"], tuple(self.joint_index[j] for j in RIG_JOINTS) if self.rig else (),
            self.mount if self.rig else None, self.sphere_column, p.servo is Servo.MOTOR,
            tuple(float(x) for x in self._trunk_com_offset))
        limits = torque_limits_nm(p).tolist()
        self.torque_limits = limits
        self.torque_limit_nm = np.array(limits)
        self._kp, self._kd = [p.position_gain] * 12, [p.velocity_gain] * 12
        self.kp_nm_rad = np.tile(np.asarray(p.kp_nm_rad, float), 2)
        self.kd_nm_s_rad = np.tile(np.asarray(p.kd_nm_s_rad, float), 2)
        if p.servo is Servo.IMPEDANCE:
            # Torque control needs PyBullet's default velocity motors off.
            pb.setJointMotorControlArray(self.robot, self.actuated, pb.VELOCITY_CONTROL,
                                         forces=[0.0] * len(self.actuated), physicsClientId=c)
            self._check_servo_stability()
        self.toe_inertia_kg_m2 = inertia_about_axis_y(c, self.robot, self.toes)
        toe_damping = p.contact.toe_damping_nm_s_rad
        self.toe_damping_eff = toe_damping / (1 + toe_damping * p.dt_s / self.toe_inertia_kg_m2)

    def joint_inertia_kg_m2(self) -> np.ndarray:
        """(12, 12) joint-space inertia of the actuated joints in the current posture (others held), kg·m²."""
        return joint_space_inertia(self.client, self.robot, self.actuated, floating_base=not self.rig)

    def _check_servo_stability(self) -> None:
        """:func:`gaitlab.sim.params.check_servo_stability` at the joint-space inertia of the neutral posture."""
        check_servo_stability(self.params, self.joint_inertia_kg_m2(), self.kp_nm_rad, self.kd_nm_s_rad)

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---------------------------------------------------------------- posture
    def set_posture(self, q_actuated_rad: np.ndarray, trunk_xy_m=(0.0, 0.0), *, clearance_m: float = 0.0,
                    trunk_height_m: float | None = None, toe_rad: float = 0.0) -> float:
        """Put the robot in a posture (toes at ``toe_rad``, zero velocity), trunk upright.

        The trunk origin is placed at ``trunk_xy_m`` and at the height that sets the lowest
        sphere ``clearance_m`` above the ground (or at ``trunk_height_m`` when given).
        Returns the trunk origin's height in m.
        """
        set_joint_positions(self.layout, np.asarray(q_actuated_rad, float), toe_rad)
        place_trunk(self.layout, np.array([trunk_xy_m[0], trunk_xy_m[1], 0.0]))
        if trunk_height_m is None:
            centres = link_positions(self.layout, self.sphere_links, frames=True)[:, 2]
            trunk_height_m = -(centres - np.array([site.radius_m for site in self.sphere_sites])).min() + clearance_m
        place_trunk(self.layout, np.array([trunk_xy_m[0], trunk_xy_m[1], trunk_height_m]))
        return float(trunk_height_m)

    def whole_body_com_in_world_m(self) -> np.ndarray:
        """Whole-body CoM of the current state (m)."""
        return np.average(link_positions(self.layout, self.body_links, frames=False), axis=0, weights=self.link_mass_kg)

    def quiet_stance_posture(self) -> np.ndarray:
        """Quiet-stance posture: the whole body leans forward at the ankles, trunk upright.

        Straight legs with the trunk's CoM over the hips put the CoM behind the centroid
        of the foot spheres, and the rigid body then rocks onto its heels. People stand
        with the CoM a few cm in front of the ankle by a small forward lean at the ankles;
        this finds the ankle dorsiflexion (with equal hip extension, so the trunk stays
        upright) that puts the CoM over the centroid of the foot-link spheres.
        Returns the 12 actuated angles in rad.
        """
        def offset(lean: float) -> float:
            q = np.zeros(12)
            for s in SIDES:
                q[ACTUATED_JOINTS.index(f"{s}_ankle_pitch")] = lean
                q[ACTUATED_JOINTS.index(f"{s}_hip_pitch")] = -lean
            self.set_posture(q)
            com = self.whole_body_com_in_world_m()
            feet = [li for li, site in zip(self.sphere_links, self.sphere_sites) if not site.on_toe]
            return com[0] - link_positions(self.layout, feet, frames=True)[:, 0].mean()

        lean = 0.0
        for _ in range(3):  # secant steps on a nearly linear function
            f0, f1 = offset(lean), offset(lean + 0.01)
            lean -= f0 * 0.01 / (f1 - f0)
        q = np.zeros(12)
        for s in SIDES:
            q[ACTUATED_JOINTS.index(f"{s}_ankle_pitch")] = lean
            q[ACTUATED_JOINTS.index(f"{s}_hip_pitch")] = -lean
        self.set_posture(q)
        return q

    # ------------------------------------------------------------------- loop
    def new_log(self, n_steps: int) -> SimLog:
        side = np.array([n[0] for n in self.sphere_names])
        switch = np.array([site.switch for site in self.sphere_sites])
        on_toe = [site.on_toe for site in self.sphere_sites]
        return SimLog.empty(n_steps, self.params.dt_s, ALL_JOINTS, BODY_LINKS, self.link_mass_kg,
                            self.link_inertia, self.sphere_names, side, switch, self.spec.sphere_radius_m, self.rig,
                            sphere_on_toe=on_toe, gravity_m_s2=self.params.gravity_m_s2)

    def hold(self, q_actuated_rad: np.ndarray, duration_s: float, tau_ff_nm: np.ndarray | None = None, *,
             hold_trunk: bool = False) -> None:
        """Track a constant posture for ``duration_s`` without logging (settling).

        ``tau_ff_nm`` (12,) is the impedance servo's feed-forward torque for that posture
        (e.g. the plan's first step); zero when not given. ``hold_trunk`` (rig only) keeps the
        trunk where it is meanwhile (the rig's joints locked), so the feet settle into their
        contacts under the planned loads while the body stays on its planned path; the rig's
        joints are passive again afterwards.
        """
        c = self.client
        q = np.asarray(q_actuated_rad, float)
        zeros = np.zeros(len(self.actuated))
        tau_ff = zeros if tau_ff_nm is None else np.asarray(tau_ff_nm, float)
        rig = [self.joint_index[j] for j in RIG_JOINTS] if (hold_trunk and self.rig) else []
        if rig:
            here = [s[0] for s in pb.getJointStates(self.robot, rig, physicsClientId=c)]
            pb.setJointMotorControlArray(self.robot, rig, pb.POSITION_CONTROL, targetPositions=here,
                                         forces=[1e5] * 3, physicsClientId=c)
        for _ in range(int(round(duration_s / self.params.dt_s))):
            self._command(q, zeros, tau_ff=tau_ff)
            pb.stepSimulation(physicsClientId=c)
        if rig:
            pb.setJointMotorControlArray(self.robot, rig, pb.VELOCITY_CONTROL, forces=[0.0] * 3, physicsClientId=c)

    def _joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) of the 14 joints (actuated, then toes) as PyBullet has them now."""
        joints = pb.getJointStates(self.robot, self.all_joints, physicsClientId=self.client)  # [0] q, [1] q̇
        position, velocity = zip(*((j[0], j[1]) for j in joints))
        return np.array(position), np.array(velocity)

    def _command(self, q_target: np.ndarray, qd_target: np.ndarray, state=None, tau_ff=None) -> np.ndarray:
        """Send one control step; return the applied torques (14,) N·m (actuated, then toes).

        ``state`` = (q, q̇) (14,) of the joints when already known (the previous step's
        reading); read from PyBullet otherwise. ``tau_ff`` (12,) is the impedance servo's
        feed-forward torque.
        """
        c, p = self.client, self.params
        q, qd = state if state is not None else self._joint_state()
        tau = np.empty(14)
        tau[12:] = -p.contact.toe_stiffness_nm_rad * q[12:] - self.toe_damping_eff * qd[12:]
        if p.servo is Servo.IMPEDANCE:
            tau[:12] = self.kp_nm_rad * (q_target - q[:12]) + self.kd_nm_s_rad * (qd_target - qd[:12])
            if tau_ff is not None:
                tau[:12] += tau_ff
            np.clip(tau[:12], -self.torque_limit_nm, self.torque_limit_nm, out=tau[:12])
            pb.setJointMotorControlArray(self.robot, self.all_joints, pb.TORQUE_CONTROL, forces=tau,
                                         physicsClientId=c)
        else:
            pb.setJointMotorControlArray(
                self.robot, self.actuated, pb.POSITION_CONTROL, targetPositions=q_target,
                targetVelocities=qd_target, positionGains=self._kp, velocityGains=self._kd,
                forces=self.torque_limits, physicsClientId=c)
            pb.setJointMotorControlArray(self.robot, self.toes, pb.TORQUE_CONTROL, forces=tau[12:],
                                         physicsClientId=c)
            tau[:12] = np.nan  # the motor's torque is read back after the step
        return tau

    def run(self, q_target_rad: np.ndarray, qd_target_rad_s: np.ndarray, tau_ff_nm: np.ndarray | None = None, *,
            feedback: Feedback | None = None, push: TrunkPush | None = None,
            limits: FaultLimits | None = FaultLimits(), progress: Callable[[int], None] | None = None,
            should_stop: Callable[[], bool] | None = None) -> tuple[SimLog, dict]:
        """Track the targets (N, 12) step by step and log every step.

        ``tau_ff_nm`` (N, 12): the impedance servo's feed-forward torques (N·m), zero when
        not given; ``feedback``: a :class:`gaitlab.sim.feedback.Feedback` law added to it each step
        (:class:`TrunkFeedback` on the trunk's path, :class:`BalanceFeedback` for a free biped;
        impedance servo only: the motor servo ignores both); ``push``: a :class:`TrunkPush` on the
        trunk (a disturbance). Returns the log (truncated to the steps simulated) and an outcome dict
        ``{"status": "ok"|fell|diverged|tracking_lost|interrupted, "reason", "step", "time_s", "wall_s"}``.
        ``progress(k)`` is called every 100 steps with the number of steps done.
        """
        q_target_rad = np.asarray(q_target_rad, float)
        qd_target_rad_s = np.asarray(qd_target_rad_s, float)
        n = len(q_target_rad)
        if q_target_rad.shape != (n, 12) or qd_target_rad_s.shape != (n, 12):
            raise InputError(f"targets must be (N, 12) arrays, got {q_target_rad.shape} and {qd_target_rad_s.shape}")
        tau_ff_given = tau_ff_nm is not None
        tau_ff_nm = np.zeros((n, 12)) if tau_ff_nm is None else np.asarray(tau_ff_nm, float)
        if tau_ff_nm.shape != (n, 12):
            raise InputError(f"feed-forward torques must be ({n}, 12), got {tau_ff_nm.shape}")
        feedback = feedback if self.params.servo is Servo.IMPEDANCE else None
        if feedback is not None:
            feedback.check(n)
        log = self.new_log(n)
        # Targets and times are known in advance: the log holds the given targets (not copies; read only), times once
        log.q_target_rad, log.qd_target_rad_s = q_target_rad, qd_target_rad_s
        log.time_s[:] = np.arange(1, n + 1) * self.params.dt_s
        outcome = {"status": "ok", "reason": "", "step": n, "time_s": n * self.params.dt_s}
        c = self.client
        start_height = trunk_origin(self.layout)[2]
        over_since, last_check = -1, -1
        t0 = time.perf_counter()
        # The state before the first step, for the feedback's first step (later steps read the log's last row).
        initial = self.new_log(1)
        self._read_state(initial, 0, np.zeros(14))
        self._min_contact_distance_m = 0.0
        push_steps = (range(0) if push is None else
                      range(int(round(push.start_s / self.params.dt_s)),
                            int(round((push.start_s + push.duration_s) / self.params.dt_s))))
        # The loop's parts; with the profiling hook on, each is called through a timer instead.
        command, step, read_state, check = self._command, pb.stepSimulation, self._read_state, self._check
        law = None if feedback is None else feedback.torque_nm
        if self.profile is not None:
            command, step, read_state, check, law = timed_parts(
                self.profile, command=command, step=step, read_state=read_state, fault_check=check, feedback=law)
        try:
            state = self._joint_state()
            for k in range(n):
                ff = tau_ff_nm[k]
                if law is not None:
                    ff = ff + (law(k, log, k - 1) if k else law(k, initial, 0))
                if k in push_steps:
                    self.apply_trunk_force(push.force_in_world_n)
                tau = command(q_target_rad[k], qd_target_rad_s[k], state, ff)
                step(physicsClientId=c)
                read_state(log, k, tau)
                state = (log.q_rad[k], log.qd_rad_s[k])
                log.n_filled = k + 1
                if limits is not None and k % limits.check_every == 0:
                    fault, over_since = check(log, k, start_height, limits, over_since, last_check)
                    last_check = k
                    self._min_contact_distance_m = 0.0
                    if fault:
                        outcome.update(status=fault[0], reason=fault[1], step=k, time_s=float(log.time_s[k]))
                        break
                if progress is not None and k % 100 == 99:
                    progress(k + 1)
                if should_stop is not None and k % 100 == 99 and should_stop():
                    outcome.update(status="interrupted", reason="stopped by the user", step=k,
                                   time_s=float(log.time_s[k]))
                    break
        except KeyboardInterrupt as exc:
            last = log.n_filled - 1  # the last complete step; step k may be half written
            signame = exc.args[0] if exc.args else "SIGINT"
            outcome.update(status="interrupted", reason=f"interrupted ({signame})", step=last,
                           time_s=float(log.time_s[last]) if last >= 0 else 0.0)
        n_ok = log.n_filled
        finite = (np.isfinite(log.q_rad[:n_ok]).all(axis=1)
                  & np.isfinite(log.link_orientation_xyzw[:n_ok]).all(axis=(1, 2))
                  & np.isfinite(log.link_com_position_in_world_m[:n_ok]).all(axis=(1, 2)))
        if not finite.all():  # keep the rows before the solver produced NaN/inf
            log.n_filled = int(np.argmin(finite))
            outcome.update(step=log.n_filled - 1, time_s=float(log.time_s[log.n_filled - 1]) if log.n_filled else 0.0)
        outcome["wall_s"] = time.perf_counter() - t0
        if self.profile is not None:
            self.profile["total"] += outcome["wall_s"]
            self.profile["steps"] += log.n_filled
            self.profile["runs"].append({"servo": self.params.servo.value, "steps": log.n_filled,
                                         "feedforward": self.params.servo is Servo.IMPEDANCE and tau_ff_given,
                                         "feedback": None if feedback is None else type(feedback).__name__})
        log = log.truncated()
        self._post_process(log)
        return log, outcome

    def step(self) -> None:
        """One bare ``stepSimulation``, no command (the bench's baseline: the motor's targets persist)."""
        pb.stepSimulation(physicsClientId=self.client)

    def loaded_sphere_count(self) -> int:
        """How many contact points carry a normal force now."""
        points = pb.getContactPoints(bodyA=self.robot, bodyB=self.plane, physicsClientId=self.client)
        return sum(1 for pt in points if pt[9] > 0)  # [9] normal force

    def apply_trunk_force(self, force_in_world_n) -> None:
        """Push the trunk at its CoM with ``force_in_world_n`` (3,) N for the next step (a disturbance)."""
        pb.applyExternalForce(self.robot, self.layout.trunk_link, [float(f) for f in force_in_world_n],
                              trunk_com_position(self.layout).tolist(), pb.WORLD_FRAME, physicsClientId=self.client)

    def trunk_origin_in_world_m(self) -> np.ndarray:
        """(3,) the trunk frame origin (pelvis centre) now, m."""
        return trunk_origin(self.layout)

    def set_velocities(self, qd_actuated_rad_s: np.ndarray, trunk_velocity_in_world_m_s) -> None:
        """Give the joints and the trunk a velocity (the plan's at its first step), positions kept."""
        set_velocities(self.layout, np.asarray(qd_actuated_rad_s, float), trunk_velocity_in_world_m_s)

    def _read_state(self, log: SimLog, k: int, tau: np.ndarray) -> None:
        """Fill row ``k`` of ``log`` (:func:`gaitlab.sim.engine.read_state`); ``tau`` (14,) is what
        :meth:`_command` applied."""
        self._min_contact_distance_m = min(self._min_contact_distance_m,
                                           read_state(self.layout, log, k, tau))

    def _check(self, log: SimLog, k: int, start_height: float, limits: FaultLimits, over_since: int,
               last_check: int = -1):
        """:func:`gaitlab.sim.params.check_faults` for this body and the contacts read since the last check."""
        return check_faults(log, k, start_height, limits, over_since, last_check,
                            trunk_com_height_m=self._trunk_com_offset[2], free_trunk=not self.rig,
                            min_contact_distance_m=self._min_contact_distance_m, dt_s=self.params.dt_s)

    def _post_process(self, log: SimLog) -> None:
        """The columns derived after the loop (:func:`gaitlab.sim.simlog.derive_sphere_columns`)."""
        derive_sphere_columns(log, self._sphere_parent_col, self._sphere_offset, self._trunk_com_offset
                              if self.trunk_is_base else None, radii_m=[site.radius_m for site in self.sphere_sites])


__all__ = ["Simulator"]
