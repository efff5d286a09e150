"""The retarget (gaitlab.motion.retarget.pipeline): planted stance feet, angles near the source, a smooth trunk.

On the embedded DeepMimic clip (two cycles) and on the development walk (skipped when
../shared/data is absent), everything checked from the plan alone through Wilson's leg FK
(tests/replays.py):

- every stance foot holds still: its ankle is where the loaded-foot model (rockers, the
  contact's give) puts it over the stance's one foothold, to 0.1 mm, except for what the leg
  IK's reach saturation takes off; over whole stances within 2 mm;
- the joint angles stay near the source's (RMS, printed);
- the trunk path's acceleration is a body's (RMS per axis);
- the swing foot clears the ground and the heel lands slowly;
- ``sagittal=True`` zeroes the locked joints exactly and keeps the trunk in its plane;
- a straight walk planned for Wilson itself comes back with small changes;
- the trunk solve's windows give the whole-trial solution (10 µm, 0.01°), its block elimination
  solves its normal equations, and the reach-limited leg IK's analytic derivative is its central
  differences';
- bad input raises InputError.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitlab.errors import InputError
from gaitlab.model.body import ACTUATED_JOINTS, SAGITTAL_LOCK, SIDES
from gaitlab.motion.retarget.pipeline import RetargetParams, retarget, source_plan
from gaitlab.motion.retarget.reach import ReachLimitedLegs
from gaitlab.motion.retarget.normal_matrix import CouplingPattern, NormalMatrix
from gaitlab.motion.trials.trial import JointTrial
from gaitlab.runlength import true_runs as runs
from replays import (DT, PARAMS, SPEC, clip_trial, com_fn, plan_of, planned_feet, rig_model, reach_shortening_m,
                     synthetic_walk, walk_trial)

SOURCES = ["clip", "walk"]


@pytest.fixture(scope="module", params=SOURCES)
def source(request):
    plan = plan_of(request.param)
    if plan is None:
        pytest.skip("development data ../shared/data/walk_subject11 not present")
    return request.param, plan


def _stances(plan, k):
    return runs(plan.stance[:, k])


# ------------------------------------------------------------------------ planted feet
def _planted_feet(plan) -> tuple[float, float, int]:
    """Check each stance foot's pose; return how far its ankle is from the loaded-foot model over
    its foothold once the leg IK's reach saturation is added back (m), how far without (m), and
    the stance samples whose leg the saturation shortens by more than 0.25 mm."""
    feet = planned_feet(plan)
    residual, error, saturated = 0.0, 0.0, 0
    for k, side in enumerate(SIDES):
        foot = feet[side]
        euler = Rotation.from_matrix(foot.rotations[:, 5]).as_euler("ZYX")
        hip = plan.trunk_position_in_world_m + np.array([0.0, SPEC.hip_y_m(side), 0.0])
        along_leg = (foot.positions[:, 5] - hip) / foot.hip_ankle_m[:, None]
        shortening = reach_shortening_m(foot.hip_ankle_m)
        for a, b in _stances(plan, k):
            assert np.ptp(plan.foothold_in_world_m[a:b, k], axis=0).max() == 0.0  # one foothold per stance
            off = foot.implied_foothold[a:b] - plan.foothold_in_world_m[a:b, k]
            residual = max(residual, float(np.abs(off + shortening[a:b, None] * along_leg[a:b]).max()))
            error = max(error, float(np.abs(off).max()))
            saturated += int((shortening[a:b] > 0.25e-3).sum())
            np.testing.assert_allclose(euler[a:b, 0], plan.heading_rad[a:b, k], atol=1e-6)
            np.testing.assert_allclose(euler[a:b, 1], plan.pitch_rad[a:b, k], atol=1e-6)
            np.testing.assert_allclose(euler[a:b, 2], 0.0, atol=1e-6)
            np.testing.assert_allclose(foot.planned_toe_rad[a:b], plan.toe_rad[a:b, k], atol=math.radians(0.25))
    return residual, error, saturated


def test_stance_feet_are_planted_but_for_the_legs_reach(source):
    """Over every stance sample the planted ankle is where the loaded-foot model puts it over the
    plan's one foothold, to 0.1 mm, once the leg IK's reach saturation (which pulls the ankle
    towards the hip, :func:`replays.reach_shortening_m`) is added back; the foot has the planned
    heading and pitch and no roll, and the planned toe angle is the loaded-foot model's (0.25°: the
    plan's loads come from its last pass)."""
    name, plan = source
    residual, error, saturated = _planted_feet(plan)
    print(f"{name}: planted foot {1000 * residual:.3f} mm from the model once the reach saturation is added "
          f"back; {1000 * error:.2f} mm from its foothold at most; {saturated} of {int(plan.stance.sum())} "
          f"stance samples with the leg shortened by > 0.25 mm")
    assert residual < 0.1e-3  # m (the plan's loads come from its last pass, the check's from the plan)


@pytest.mark.parametrize("name", [
    "clip", "walk"])
def test_stance_feet_hold_still_over_the_whole_stance(name):
    """The whole stance, heel strike included: within 2 mm (the leg IK's reach saturation shortens
    the clip's stance legs by up to 1.4-1.6 mm for the first ~10 ms after its heel strikes)."""
    plan = plan_of(name)
    if plan is None:
        pytest.skip("development data not present")
    feet = planned_feet(plan)
    worst = 0.0
    for k, side in enumerate(SIDES):
        for a, b in _stances(plan, k):
            error = feet[side].implied_foothold[a:b] - plan.foothold_in_world_m[a:b, k]
            worst = max(worst, float(np.abs(error).max()))
    print(f"{name}: planted foot within {1000 * worst:.2f} mm of its foothold over whole stances")
    assert worst < 2e-3


# ------------------------------------------------------------------------ the source's angles
def test_angles_stay_near_the_source(source):
    """Sagittal joints (hip pitch, knee, ankle pitch) within 5° RMS of the source; the frontal and
    transverse ones within 7° RMS (the retarget holds each stance foot at one heading, flat in roll);
    the report says the same numbers."""
    name, plan = source
    diff = np.degrees(plan.q_rad - plan.source_q_rad)
    rms = np.sqrt(np.mean(diff**2, axis=0))
    print(f"{name}: RMS change from the source (deg):", dict(zip(ACTUATED_JOINTS, rms.round(2))))
    for j, joint in enumerate(ACTUATED_JOINTS):
        assert plan.report["change_from_source_deg"][joint]["rms"] == pytest.approx(rms[j], rel=1e-9)
        limit = 5.0 if joint[2:] in ("hip_pitch", "knee", "ankle_pitch") else 7.0
        assert rms[j] < limit, joint
    source_trial = {"clip": clip_trial, "walk": walk_trial}[name]()
    np.testing.assert_array_equal(plan.source_q_rad, source_trial.angles_rad)


def test_trunk_path_accelerates_like_a_body(source):
    name, plan = source
    acc = np.gradient(np.gradient(plan.trunk_position_in_world_m, DT, axis=0), DT, axis=0)
    rms = np.sqrt(np.mean(acc**2, axis=0))
    print(f"{name}: trunk acceleration RMS {rms.round(2)} m/s² (x, y, z), peak {np.abs(acc).max(axis=0).round(1)}")
    assert np.all(rms < 3.0)
    np.testing.assert_allclose(plan.report["trunk_acceleration_rms_m_s2"], rms, rtol=1e-9)


# ------------------------------------------------------------------------ swing and landing
def test_swing_foot_clears_the_ground(source):
    """Every swing sphere stays above −0.5 mm, except the toe link's during the first
    ``swing_blend_s`` after lift-off (the toe-off blend, where the planned toe is already
    straight while the foot still pitches over it); the foot link's spheres clear it there too."""
    name, plan = source
    feet = planned_feet(plan)
    lowest = {}
    for k, side in enumerate(SIDES):
        foot = feet[side]
        for a, b in runs(~plan.stance[:, k]):
            since = (np.arange(a, b) - (a - 1)) * DT if a > 0 else np.full(b - a, np.inf)
            blend = since <= PARAMS.swing_blend_s
            after = np.minimum(foot.lowest_foot_m[a:b], foot.lowest_toe_m[a:b])[~blend]
            lowest.setdefault("after the blend", []).append(after.min() if len(after) else np.inf)
            lowest.setdefault("foot link in the blend", []).append(
                foot.lowest_foot_m[a:b][blend].min() if blend.any() else np.inf)
    low = {key: 1000 * min(v) for key, v in lowest.items()}
    print(f"{name}: lowest swing points (mm): {low}")
    assert all(v >= -0.5 for v in low.values())


@pytest.mark.parametrize("name", [
    "clip", "walk"])
def test_heel_lands_slowly(name):
    """At each heel strike (toes up at the first stance sample) the heel sphere comes down slower than 0.3 m/s."""
    plan = plan_of(name)
    if plan is None:
        pytest.skip("development data not present")
    feet = planned_feet(plan)
    speeds = []
    for k, side in enumerate(SIDES):
        vz = np.gradient(feet[side].heel_centre[:, 2], DT)
        for a, _ in _stances(plan, k):
            if a > 0 and plan.pitch_rad[a, k] < 0:
                speeds.append(-float(vz[a]))
    print(f"{name}: heel vertical speed at touch-down {np.round(speeds, 3)} m/s")
    assert speeds and max(speeds) < 0.3


# ------------------------------------------------------------------------ sagittal
@pytest.mark.parametrize("name", SOURCES)
def test_sagittal_retarget_locks_exactly_and_keeps_the_trunk_in_its_plane(name):
    plan = plan_of(name, sagittal=True)
    if plan is None:
        pytest.skip("development data not present")
    locked = [ACTUATED_JOINTS.index(f"{s}_{j}") for s in SIDES for j in SAGITTAL_LOCK]
    assert np.all(plan.q_rad[:, locked] == 0.0)
    assert plan.report["sagittal"] is True
    y = plan.trunk_position_in_world_m[:, 1]
    assert np.ptp(y) < 1e-9 and abs(y.mean()) < 1e-9  # no lateral motion
    np.testing.assert_array_equal(plan.heading_rad, 0.0)  # feet straight ahead
    for k, side in enumerate(SIDES):  # at hip width
        in_stance = plan.stance[:, k]
        np.testing.assert_allclose(plan.foothold_in_world_m[in_stance, k, 1], SPEC.hip_y_m(side), atol=1e-9)
    # the feet are still planted, in their plane
    assert _planted_feet(plan)[0] < 0.1e-3  # m


# ------------------------------------------------------------------------ a consistent walk
def test_a_straight_walk_planned_for_wilson_comes_back_nearly_unchanged():
    """Wilson's own straight walk (ZMP preview, flat feet, 0.15 m steps, 0.2 m step width): the
    retarget changes every joint by less than 1.5° RMS (3.5° at most), keeps the strides within 2 cm
    and the step width within 3 cm, the trunk height within 3 mm, the speed within 5 % — away
    from the trial's last 0.1 s, where it ends while a foot lifts off and the stance rule (lift-off
    when the foot stops moving backward) holds that foot down to the end: there 5° and 4 mm."""
    trial, walk, start = synthetic_walk()
    plan = plan_of("synthetic")
    diff = np.degrees(plan.q_rad - trial.angles_rad)
    rms, peak = np.sqrt(np.mean(diff**2, axis=0)), np.abs(diff).max(axis=0)
    print("synthetic walk: RMS / max change (deg):",
          {j: (round(r, 2), round(p, 2)) for j, r, p in zip(ACTUATED_JOINTS, rms, peak)})
    inner = int(round(0.1 / plan.dt_s))
    assert np.all(rms < 1.5) and np.all(np.abs(diff[inner:-inner]).max(axis=0) < 3.5) and np.all(peak < 5.0)
    # hip yaw: the source has none and the plan adds none
    yaw = [ACTUATED_JOINTS.index(f"{s}_hip_yaw") for s in SIDES]
    assert np.abs(plan.q_rad[:, yaw]).max() < 1e-6
    footholds = plan.report["footholds_in_world_m"]
    for side in ("left", "right"):
        x = np.array([f[0] for f in footholds[side]])
        strides = np.diff(x)
        assert len(strides) >= 2
        assert np.all(np.abs(strides - 0.30) < 0.02), strides
    width = np.mean([f[1] for f in footholds["left"]]) - np.mean([f[1] for f in footholds["right"]])
    assert abs(width - 0.20) < 0.03, width
    source_trunk = walk.trunk_position_in_world_m[start:start + len(plan.time_s)]
    dz = plan.trunk_position_in_world_m[:, 2] - source_trunk[:, 2]
    assert np.ptp(dz[inner:-inner]) < 3e-3 and np.ptp(dz) < 4e-3 and abs(dz.mean()) < 3e-3
    travel = np.ptp(plan.trunk_position_in_world_m[:, 0]), np.ptp(source_trunk[:, 0])
    print(f"synthetic walk: trunk travels {travel[0]:.3f} m (source {travel[1]:.3f} m), "
          f"step width {width:.3f} m, height change {1000 * dz.mean():.1f} mm")
    assert travel[0] == pytest.approx(travel[1], rel=0.05)


# ------------------------------------------------------------------------ the thesis's replay
def test_source_plan_keeps_the_source_angles_and_the_same_stance():
    trial = synthetic_walk()[0]
    plan = source_plan(trial, SPEC)
    np.testing.assert_array_equal(plan.q_rad, trial.angles_rad)
    np.testing.assert_array_equal(plan.stance, plan_of("synthetic").stance)
    np.testing.assert_array_equal(plan.load_share, plan_of("synthetic").load_share)


def test_window_cuts_every_array_alike():
    plan = plan_of("clip")
    cut = plan.window(100, 700)
    assert len(cut.time_s) == 600 and cut.time_s[0] == 0.0
    np.testing.assert_array_equal(cut.q_rad, plan.q_rad[100:700])
    np.testing.assert_array_equal(cut.foothold_in_world_m, plan.foothold_in_world_m[100:700])
    np.testing.assert_array_equal(cut.stance, plan.stance[100:700])


# ------------------------------------------------------------------------ the trunk solve
@pytest.mark.parametrize("name", ["clip", "walk"])
def test_trunk_windows_give_the_whole_trial_solution(name):
    """Solved in 1 s windows (each with the default 2 s lookahead: the clip in 3, the walk in 2),
    the plan is the whole-trial solve's to 10 µm in the trunk path and the footholds and 0.01° in
    every joint (measured: ≈ 2 µm, 0.0004° on the clip; 2 µm, 0.0025° on the walk, whose nearly
    straight stance knees make its angles ≈ 20 rad/m sensitive to the trunk)."""
    trial = {"clip": clip_trial, "walk": walk_trial}[name]()
    if trial is None:
        pytest.skip("development data not present")
    assert trial.duration_s < PARAMS.trunk_window_s  # so the cached plan is one window: the whole trial
    whole = plan_of(name)
    windowed = retarget(trial, SPEC, rig_model().body_mass_kg, com_fn,
                        params=replace(PARAMS, trunk_window_s=1.0))
    trunk_m = np.abs(windowed.trunk_position_in_world_m - whole.trunk_position_in_world_m).max()
    foothold_m = np.abs(windowed.foothold_in_world_m - whole.foothold_in_world_m).max()
    joints_deg = np.degrees(np.abs(windowed.q_rad - whole.q_rad).max())
    print(f"{name}: windows vs whole trial: trunk {1e6 * trunk_m:.2f} µm, footholds {1e6 * foothold_m:.2f} µm, "
          f"joints {joints_deg:.5f} deg")
    assert trunk_m < 10e-6 and foothold_m < 10e-6 and joints_deg < 0.01


def test_reach_limited_ik_derivative_is_its_central_differences():
    """The analytic ∂q/∂ankle and ∂(shortfall)/∂ankle of the reach-limited leg IK against central
    differences (h = 1 µm) on random poses from a bent knee to beyond full extension (the
    saturation band included): 1e-6 relative to the largest entry."""
    legs = ReachLimitedLegs(SPEC, PARAMS)
    rng = np.random.default_rng(7)
    n = 500
    reach = SPEC.thigh_length_m + SPEC.shank_length_m
    for side in SIDES:
        direction = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-0.2, 0.2, n), -np.ones(n)])
        direction /= np.linalg.norm(direction, axis=1)[:, None]
        ankle = np.array([0.0, SPEC.hip_y_m(side), 0.0]) + direction * rng.uniform(0.6, 1.02, n)[:, None] * reach
        rotation = Rotation.from_euler("ZYX", rng.uniform(-0.4, 0.4, size=(n, 3))).as_matrix()
        q, short, dq, dshort = legs.ik_with_jacobian(side, ankle, rotation)
        np.testing.assert_array_equal(q, legs.ik(side, ankle, rotation)[0])
        assert (short > 0).any()  # some poses are in the saturation band
        h = 1e-6
        for a in range(3):
            e = np.zeros(3)
            e[a] = h
            q_plus, s_plus = legs.ik(side, ankle + e, rotation)
            q_minus, s_minus = legs.ik(side, ankle - e, rotation)
            assert np.abs(dq[:, :, a] - (q_plus - q_minus) / (2 * h)).max() < 1e-6 * np.abs(dq).max()
            assert np.abs(dshort[:, a] - (s_plus - s_minus) / (2 * h)).max() < 1e-6


def test_normal_matrix_block_elimination_solves_the_system():
    """The trunk solve's block elimination (banded Cholesky of the trunk block, Schur complement
    on the footholds) against a dense solve of the same symmetric positive definite system, built
    like the solve's: a banded trunk block (bandwidth 6) and footholds coupled to runs of samples."""
    import scipy.sparse as sp
    rng = np.random.default_rng(3)
    n_trunk, n_feet = 300, 8
    rows = []
    for i in range(n_trunk - 6):  # local rows over 7 neighbouring unknowns, like the smoothing rows
        row = np.zeros(n_trunk + n_feet)
        row[i:i + 7] = rng.normal(size=7)
        rows.append(row)
    for f in range(n_feet):  # each foothold tied to a run of trunk unknowns
        start = rng.integers(0, n_trunk - 60)
        for i in range(start, start + 60, 3):
            row = np.zeros(n_trunk + n_feet)
            row[i:i + 3], row[n_trunk + f] = rng.normal(size=3), rng.normal()
            rows.append(row)
    jac = np.array(rows)
    a = jac.T @ jac + 1e-6 * np.eye(n_trunk + n_feet)
    b = rng.normal(size=n_trunk + n_feet)
    x = NormalMatrix.from_sparse(sp.csr_matrix(a), n_trunk).solve(b)
    np.testing.assert_allclose(a @ x, b, atol=1e-9 * np.abs(b).max())
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-8, atol=1e-10)


def test_coupling_pattern_is_the_sparse_sum():
    """The trunk solve writes the legs' blocks into a fixed sparsity pattern once per window and pass: each
    iteration's coupling must be exactly the base coupling plus those blocks (entries shared with the base,
    entries of their own, held footholds' rows absent), as the sparse sum gives it."""
    import scipy.sparse as sp
    rng = np.random.default_rng(4)
    shape = (90, 6)
    base = sp.random(*shape, density=0.1, random_state=5, format="csr")
    rows, cols = rng.integers(0, shape[0], 40), rng.integers(0, shape[1], 40)
    keep = np.unique(rows * shape[1] + cols, return_index=True)[1]  # the legs' entries are distinct
    rows, cols = rows[keep], cols[keep]
    pattern = CouplingPattern(base, rows, cols)
    for _ in range(2):  # reused: the base is not changed by an iteration
        values = rng.normal(size=len(rows))
        got = pattern.with_values([values[:7], values[7:]])
        want = base + sp.csr_matrix((values, (rows, cols)), shape=shape)
        np.testing.assert_array_equal(got.toarray(), want.toarray())


# ------------------------------------------------------------------------ bad input
def _trial(time_s, q, meta=None):
    return JointTrial(np.asarray(time_s, float), np.asarray(q, float), "test", meta=meta or {})


def test_bad_input_raises_input_error():
    mass = rig_model().body_mass_kg
    walk = synthetic_walk()[0]
    n = 400
    q = walk.angles_rad[:n]
    # non-uniform sampling
    time_s = np.arange(n) * DT
    time_s[200:] += 0.0005
    with pytest.raises(InputError, match="uniform sampling"):
        retarget(_trial(time_s, q), SPEC, mass, com_fn)
    with pytest.raises(InputError, match="uniform sampling"):
        source_plan(_trial(time_s, q), SPEC)
    # too short
    with pytest.raises(InputError, match="at least 4 samples"):
        retarget(_trial(np.arange(3) * DT, q[:3]), SPEC, mass, com_fn)
    # no stance: the source's own feet never come near its ground
    heights = np.full((n, 2), 0.2)
    with pytest.raises(InputError, match="no foot is ever in stance"):
        retarget(_trial(np.arange(n) * DT, q, {"source_foot_height_m": heights}), SPEC, mass, com_fn)
    # no stance: a body standing still (no foot ever moves backward)
    still = np.tile(q[0], (n, 1))
    with pytest.raises(InputError, match="backward"):
        retarget(_trial(np.arange(n) * DT, still), SPEC, mass, com_fn)
    # parameters
    with pytest.raises(InputError, match="acceleration_weight_deg_per_m_s2"):
        RetargetParams(acceleration_weight_deg_per_m_s2=0.0)
    with pytest.raises(InputError, match="swing_clearance_m"):
        RetargetParams(swing_clearance_m=-0.01)
    with pytest.raises(InputError, match="iterations"):
        RetargetParams(iterations=0)
    with pytest.raises(InputError, match="trunk_window_s"):
        RetargetParams(trunk_window_s=0.0)
    with pytest.raises(InputError, match="convergence_m"):
        RetargetParams(convergence_m=0.0)

