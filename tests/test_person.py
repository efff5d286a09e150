"""The person's own trunk path (gaitlab.motion.retarget.person) and a retarget that follows it.

Physical invariants:

- a pelvis path read from an OpenSim file is the file's ``pelvis_tx/ty/tz`` in our axes
  (x forward, y left = −z, z up = y) and its lumbar angles, kept by the resampling;
- the hips are the pelvis origin less the rotated pelvis-to-hips offset, and the upper body's
  CoM is its parts' mass-weighted mean, turned with the pelvis and the lumbar rotation (checked
  against a hand computation on a synthetic pelvis path); the lean is its mean offset;
- on the development walk (skipped without ``../shared/data``) the person's whole-body CoM from
  the pelvis path, the lumbar angles and the subject's model moves as the force plates say:
  ``M (c̈ + g)`` against the plates' total force r ≥ 0.99 fore-aft and vertically, within 15 N
  RMS fore-aft (measured 0.994 / 0.999, 10 N), where the upright trunk on the hips alone is
  ≥ 35 N off (measured 47 N): the upper body's motion relative to the pelvis is that force;
- a runner's vertical CoM acceleration from its pelvis height is −g in flight (never below) and carries the
  body weight over whole steps;
- a retarget held on the CoM path of Wilson's own straight walk comes back with the walk's trunk
  (within 2 mm horizontally), the same footholds and angles within 1.5° RMS; on a treadmill (the
  same walk with its path moved back at 0.6 m/s) the belt is recognised and the plan is the
  overground one.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from replays import DEV_COORDINATES, DT, PARAMS, SPEC, com_fn, rig_model, synthetic_walk, walk_trial
from scipy.spatial.transform import Rotation
from test_opensim import known_angles_rad, opensim_hip_columns, write_mot

from gaitlab.model.osim import UpperBody
from gaitlab.motion.retarget.person import belt_speed_m_s, person_trunk
from gaitlab.motion.retarget.pipeline import retarget
from gaitlab.motion.trials.trial import PelvisPath

DEV = DEV_COORDINATES.parent


def _upper() -> UpperBody:
    return UpperBody(pelvis_origin_m=(0.07, 0.0, 0.08), pelvis_mass_kg=10.0, pelvis_com_m=(-0.02, 0.0, 0.08),
                     torso_mass_kg=30.0, torso_com_m=(-0.05, 0.0, 0.50), back_joint_m=(-0.05, 0.0, 0.16),
                     back_frame=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))


def test_a_pelvis_path_is_read_in_our_axes_and_resampled(tmp_path):
    from gaitlab.motion.trials.loaders import load_trial
    from gaitlab.motion.trials.resample import resample
    q = known_angles_rad(120)
    t = np.arange(len(q)) * 0.01
    cols = {}  # write_mot writes the time column (RATE_HZ = 100: t)
    for k, side in enumerate(("l", "r")):
        cols.update(opensim_hip_columns(side, *q[:, 6 * k:6 * k + 3].T))
        cols[f"knee_angle_{side}"] = np.degrees(q[:, 6 * k + 3])
        cols[f"ankle_angle_{side}"] = np.degrees(q[:, 6 * k + 4])
        cols[f"subtalar_angle_{side}"] = np.degrees(q[:, 6 * k + 5])
    cols.update(pelvis_tilt=5 * np.sin(t), pelvis_list=2 * np.cos(t), pelvis_rotation=3 * np.sin(2 * t),
                pelvis_tx=1.2 * t, pelvis_ty=0.95 + 0.01 * np.sin(6 * t), pelvis_tz=0.3 + 0.0 * t,
                lumbar_extension=-7 + 0 * t, lumbar_bending=1 + 0 * t, lumbar_rotation=2 * np.sin(t))
    write_mot(tmp_path / "walk.mot", cols)
    trial = load_trial(tmp_path / "walk.mot")
    path = trial.meta.pelvis_path
    np.testing.assert_allclose(path.position_m, np.column_stack([1.2 * t, -0.3 + 0 * t, 0.95 + 0.01 * np.sin(6 * t)]),
                               atol=1e-6)
    np.testing.assert_allclose(np.degrees(path.angles_rad[:, 0]), 5 * np.sin(t), atol=1e-4)
    np.testing.assert_allclose(np.degrees(path.lumbar_rad[:, 2]), 2 * np.sin(t), atol=1e-4)
    fine = resample(trial, 0.001)
    assert fine.meta.pelvis_path.position_m.shape == (len(fine.time_s), 3)
    np.testing.assert_allclose(fine.meta.pelvis_path.position_m[::10, 0], 1.2 * t[:len(fine.time_s[::10])], atol=1e-6)


def test_the_hips_and_the_upper_body_follow_the_pelvis_and_the_lumbar_angles():
    n = 400
    t = np.arange(n) * DT
    angles = np.column_stack([0.08 * np.sin(9 * t), 0.05 * np.cos(9 * t), 0.3 + 0.1 * np.sin(4.5 * t)])  # heading 0.3
    lumbar = np.column_stack([-0.12 + 0.03 * np.sin(9 * t), 0.02 + 0 * t, 0.05 * np.sin(4.5 * t)])
    origin = np.column_stack([1.3 * t, 0.1 + 0 * t, 0.95 + 0.01 * np.sin(9 * t)])
    upper = _upper()
    person = person_trunk(PelvisPath(origin, angles, lumbar), upper)
    y_up = Rotation.from_euler("x", 90, degrees=True)
    pelvis = y_up * Rotation.from_euler("ZXY", angles) * y_up.inv()
    forward = pelvis.apply([1.0, 0.0, 0.0])
    heading = np.arctan2(np.mean(np.sin(np.arctan2(forward[:, 1], forward[:, 0]))),
                         np.mean(np.cos(np.arctan2(forward[:, 1], forward[:, 0]))))
    assert person.heading_rad == pytest.approx(heading, abs=1e-12)
    walking = Rotation.from_euler("z", -heading)
    hips = walking.apply(origin - pelvis.apply(upper.pelvis_origin_m))
    hips -= hips[0] * [1.0, 1.0, 0.0]
    np.testing.assert_allclose(person.hips_m, hips, atol=1e-12)
    # by hand: the torso's CoM turned by the lumbar rotation about the back joint (OpenSim axes z, x, y in ours)
    to_ours = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    r_l = to_ours @ Rotation.from_euler("ZXY", lumbar).as_matrix() @ to_ours.T
    torso = np.asarray(upper.back_joint_m) + r_l @ (np.asarray(upper.torso_com_m) - upper.back_joint_m)
    in_trunk = (10.0 * np.asarray(upper.pelvis_com_m) + 30.0 * torso) / 40.0
    upper_com = hips + (walking * pelvis).apply(in_trunk)
    np.testing.assert_allclose(person.upper_com_m, upper_com, atol=1e-12)
    np.testing.assert_allclose(person.trunk_com_m, (upper_com - hips).mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(person.reference_m, upper_com - person.trunk_com_m, atol=1e-12)
    # the lab's walk along x, seen in the frame turned by the pelvis's mean heading
    assert np.ptp(person.hips_m[:, 0]) == pytest.approx(1.3 * t[-1] * np.cos(heading), rel=0.03)


@pytest.fixture(scope="module")
def dev_person():
    trial = walk_trial()
    if trial is None or not (DEV / "grf_walk.mot").is_file():
        pytest.skip("development data ../shared/data/walk_subject11 not present")
    from gaitlab.experiments.runner import urdf_for
    from gaitlab.model.dynamics import BodyModel
    from gaitlab.model.osim import read_subject
    from gaitlab.motion.plates.mot import read_plates
    from gaitlab.motion.retarget.person import with_trunk_com
    subject = read_subject(DEV / "subject_walk_armless.osim")
    person = person_trunk(trial.meta.pelvis_path, subject.upper_body)
    spec = with_trunk_com(subject.spec, person.trunk_com_m)
    plates = read_plates(DEV / "grf_walk.mot")
    t = trial.time_s + trial.meta.time_offset_s
    force = sum(np.column_stack([np.interp(t, plates.time_s, plates.force_in_lab_n[s][:, i]) for i in range(3)])
                for s in ("l", "r"))
    y_up_to_ours = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    force = Rotation.from_euler("z", -person.heading_rad).apply(force @ y_up_to_ours.T)
    return trial, subject, person, spec, BodyModel(urdf_for(spec, rig=True), rig=True), force, t


def _force_from(com: np.ndarray, mass_kg: float) -> np.ndarray:
    from gaitlab.motion.feedforward import lowpass
    com = lowpass(com, DT, 12.0)
    return mass_kg * (np.gradient(np.gradient(com, DT, axis=0), DT, axis=0) + [0.0, 0.0, 9.81])


def test_the_persons_com_moves_as_the_force_plates_say(dev_person):
    trial, subject, person, spec, model, plates, t = dev_person
    window = (t > 0.55) & (t < 1.70)
    mass = subject.mass_kg
    for label, com, r_min, rms_range in (
            ("person (pelvis, lumbar, legs)", person.com_m(spec, trial.angles_rad), 0.99, (0.0, 15.0)),
            ("upright trunk on the hips", model.com_in_world_m(model.configuration(trial.angles_rad, person.hips_m)),
             0.0, (35.0, np.inf))):
        force = _force_from(com, mass)
        r = [np.corrcoef(force[window, i], plates[window, i])[0, 1] for i in range(3)]
        rms = np.sqrt(np.mean((force[window] - plates[window]) ** 2, axis=0))
        print(f"{label}: M (c̈ + g) against the plates r {np.round(r, 3)}, RMS {np.round(rms, 1)} N")
        assert r[0] >= r_min and r[2] >= r_min
        assert rms_range[0] <= rms[0] <= rms_range[1]
    assert 0.0 < person.trunk_com_m[0] - subject.spec.link_inertial("trunk").com_m[0] < 0.05  # the person leans forward


def _straight_walk_target():
    trial, walk, start = synthetic_walk()
    n = len(trial.time_s)
    trunk = walk.trunk_position_in_world_m[start:start + n].copy()
    trunk[:, :2] -= trunk[0, :2]
    return trial, trunk, com_fn(trial.angles_rad, np.zeros((n, 2)), trunk)


def test_a_retarget_on_the_persons_com_path_keeps_a_consistent_walk():
    trial, trunk, com = _straight_walk_target()
    params = replace(PARAMS, reference_weight_deg_per_mm=2.0, reference_weight_z_deg_per_mm=0.05,
                     balance_weight_deg_per_m_s2=0.0)
    plan = retarget(trial, SPEC, rig_model().body_mass_kg, com_fn, params=params, com_target_m=com)
    off = plan.trunk_position_in_world_m - trunk
    rms = np.sqrt(np.mean(np.degrees(plan.q_rad - trial.angles_rad) ** 2, axis=0))
    print(f"on the walk's own CoM path: trunk off by {np.round(1000 * np.sqrt(np.mean(off ** 2, axis=0)), 2)} mm RMS, "
          f"angles {np.round(rms, 2)} deg RMS, belt {plan.report['person']['belt_speed_m_s']:.3f} m/s")
    assert np.abs(off[:, :2]).max() < 2e-3
    assert np.all(rms < 1.5)
    assert plan.report["person"]["belt_speed_m_s"] == 0.0
    np.testing.assert_allclose(plan.person_com_m, com)
    # the same walk on a treadmill: the path moved back at the belt's speed, the belt added back
    belt = 0.6
    t = trial.time_s[:, None]
    moving = retarget(trial, SPEC, rig_model().body_mass_kg, com_fn, params=params,
                      com_target_m=com - belt * np.hstack([t, 0 * t, 0 * t]))
    assert moving.report["person"]["belt_speed_m_s"] == pytest.approx(belt, abs=0.02)
    shift = moving.report["person"]["belt_speed_m_s"] - belt
    np.testing.assert_allclose(moving.trunk_position_in_world_m[:, :2] - shift * t * [1.0, 0.0],
                               plan.trunk_position_in_world_m[:, :2], atol=2e-3)


def test_belt_speed_is_zero_for_planted_feet_and_the_belt_for_moving_ones():
    n = 1000
    stance = np.zeros((n, 2), bool)
    stance[:600, 0], stance[400:, 1] = True, True
    still = {"l": np.zeros((n, 3)), "r": np.zeros((n, 3))}
    assert belt_speed_m_s(stance, still, DT, 1.2) == 0.0
    t = np.arange(n) * DT
    moving = {s: np.column_stack([-1.1 * t, 0 * t, 0 * t]) for s in ("l", "r")}
    assert belt_speed_m_s(stance, moving, DT, 1.2) == pytest.approx(1.1)


def test_a_smoothed_correction_keeps_the_slow_change_and_lands_where_planned():
    from replays import plan_of

    from gaitlab.motion.retarget.person import smoothed_correction, sole_depth_m
    plan = plan_of("synthetic")
    n = len(plan.time_s)
    q = plan.q_rad.copy()
    jitter = 0.03 * np.sin(2 * np.pi * 15.0 * plan.time_s)  # a fast 1.7° change of every joint
    q += jitter[:, None]
    jittered = replace(plan, q_rad=q)
    smooth = smoothed_correction(jittered, SPEC, 2.5, 6.0)
    reference = smoothed_correction(plan, SPEC, 2.5, 6.0)
    # the 15 Hz part is gone away from the contact edges (3 σ of the pins): the same as without it
    edges = [e for k in range(2) for e in np.flatnonzero(np.diff(plan.stance[:, k].astype(int)))]
    far = np.ones(n, bool)
    for e in edges:
        far[max(e - 150, 0):e + 150] = False
    far[:300] = far[-300:] = False
    assert far.sum() > 100
    assert np.abs(smooth.q_rad[far] - reference.q_rad[far]).max() < 0.003  # < 0.2°, from a 1.7° jitter
    # at every touch-down and lift-off the leg's angles are the (jittered) plan's: the foot is where planned
    for k in range(2):
        steps = np.diff(plan.stance[:, k].astype(int))
        for e in np.concatenate([np.flatnonzero(steps == 1) + 1, np.flatnonzero(steps == -1)]):
            np.testing.assert_allclose(smooth.q_rad[e, 6 * k:6 * k + 6], q[e, 6 * k:6 * k + 6], atol=1e-3)
    # the trunk's height takes back the loaded soles' depth change (low-passed): the load-weighted depth error
    # of the smoothed plan is smaller than without the replant
    plain = smoothed_correction(jittered, SPEC, 2.5, None)
    weight = plan.load_share * plan.stance

    def depth_error(p):
        return np.sqrt(np.mean(np.sum(weight * (sole_depth_m(SPEC, p) - sole_depth_m(SPEC, jittered)), axis=1) ** 2))
    print(f"loaded soles' depth error: {1000 * depth_error(plain):.2f} -> {1000 * depth_error(smooth):.2f} mm RMS")
    assert depth_error(smooth) < depth_error(plain)


def test_the_replant_can_follow_the_sole_raised_most():
    """``highest_sole_share`` 1: the trunk's height follows the stance sole the smoothing raised most, so that
    sole's depth error is smaller than with the load-weighted replant (0), and the trunk moves only vertically."""
    from replays import plan_of

    from gaitlab.motion.retarget.person import smoothed_correction, sole_depth_m
    plan = plan_of("synthetic")
    q = plan.q_rad + (0.03 * np.sin(2 * np.pi * 4.0 * plan.time_s))[:, None]  # 4 Hz: mostly smoothed away
    jittered = replace(plan, q_rad=q)
    by_load = smoothed_correction(jittered, SPEC, 2.5, 6.0)
    by_highest = smoothed_correction(jittered, SPEC, 2.5, 6.0, highest_sole_share=1.0)
    np.testing.assert_allclose(by_highest.q_rad, by_load.q_rad)
    np.testing.assert_allclose(by_highest.trunk_position_in_world_m[:, :2], by_load.trunk_position_in_world_m[:, :2])
    stance = plan.stance.astype(bool)

    def highest_error(p):
        change = np.where(stance, sole_depth_m(SPEC, p) - sole_depth_m(SPEC, jittered), -np.inf).max(axis=1)
        return np.sqrt(np.mean(change[stance.any(axis=1)] ** 2))
    print(f"highest sole depth error: {1000 * highest_error(by_load):.2f} -> {1000 * highest_error(by_highest):.2f} mm")
    assert highest_error(by_highest) < highest_error(by_load)


def test_the_persons_path_softens_only_the_ankle_pitch_servo():
    """On the person's path the ankle-pitch servo's stiffness is the settings' (a heel landing ~55 mm behind the
    ankle is otherwise as stiff as a contact sphere); every other gain, and every run without the path, unchanged."""
    from gaitlab.experiments.replay_setup import PERSON, person_params
    from gaitlab.model import LEG_JOINTS
    from gaitlab.sim.params import SimParams
    params = SimParams()
    assert person_params(params, None) is params
    softened = person_params(params, object())
    ankle = LEG_JOINTS.index("ankle_pitch")
    assert softened.kp_nm_rad[ankle] == PERSON.ankle_pitch_kp_nm_rad < params.kp_nm_rad[ankle]
    assert [k for i, k in enumerate(softened.kp_nm_rad) if i != ankle] == \
        [k for i, k in enumerate(params.kp_nm_rad) if i != ankle]
    assert softened.kd_nm_s_rad == params.kd_nm_s_rad
    assert person_params(SimParams(servo="motor"), object()).kp_nm_rad == params.kp_nm_rad


def test_a_runners_vertical_acceleration_is_ballistic_in_flight_and_carries_the_weight():
    """A spring-mass runner's pelvis height (stance a half-sine of force, flights ballistic; 2.7 steps/s, stance
    0.30 s of each 0.37 s step): :func:`run_vertical_acceleration_m_s2` gives −g through the flights (within
    1 m/s² once 20 ms inside, the 8 Hz low-pass rounding the edges), never less than −g, and ``M (g + a)`` over
    whole steps averages the body weight (within 1 %: the legs carry it, nothing else does)."""
    from gaitlab.motion.retarget.person import run_vertical_acceleration_m_s2
    from gaitlab.motion.trials.trial import PelvisPath
    g, dt, step, stance = 9.81, 0.001, 0.37, 0.30
    t = np.arange(0.0, 8 * step, dt)
    phase = np.mod(t, step)
    on = phase < stance
    peak = g * step / stance * np.pi / 2  # the half-sine's mean over stance carries g over the step
    accel = np.where(on, peak * np.sin(np.pi * phase / stance), 0.0) - g
    accel -= accel.mean()  # exact periodic balance on the sampled grid
    velocity = np.cumsum(accel) * dt
    velocity -= velocity.mean()
    height = 1.0 + np.cumsum(velocity) * dt
    path = PelvisPath(np.column_stack([0 * t, 0 * t, height]), np.zeros((len(t), 3)))
    a = run_vertical_acceleration_m_s2(path, dt, gravity_m_s2=g)
    assert a.min() >= -g - 1e-9
    inside = (~on) & (phase > stance + 0.02) & (phase < step - 0.02) & (t > step) & (t < t[-1] - step)
    assert inside.any() and np.max(np.abs(a[inside] + g)) <= 1.0
    middle = (t >= step) & (t < 7 * step)
    assert np.mean(g + a[middle]) == pytest.approx(g, rel=0.01)
