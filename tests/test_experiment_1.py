"""Experiment 1 end to end: the default walk (20 heel-to-toe preview steps of 0.3 m every 0.5 s, 0.6 m/s)
of the free biped on the impedance servo, against issue 11's "done when" bounds."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab import experiments
from gaitlab.motion.pattern.lipm import LEFT, RIGHT

#: A lateral push on the trunk while it stands before walking: 60 N for 0.1 s (6 N·s, ≈ 0.06 m/s).
PUSH = (1.3, 0.1, (0.0, 60.0, 0.0))


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    return experiments.experiment_1(out=tmp_path_factory.mktemp("e1") / "run")


def test_twenty_steps_at_a_persons_pace(walk) -> None:
    m = walk.metrics
    assert walk.status == "ok", m.get("stopped")
    assert m["sim"]["dt_s"] == 0.001  # s: 1 kHz
    assert m["walk"]["pattern"] == "preview" and m["walk"]["feet"] == "rolling"
    assert m["walk"]["steps_planned"] == experiments.WALK_STEPS == 20
    assert m["walk"]["steps_completed"] == 20
    assert m["walk"]["fell"] is False
    assert m["walk"]["forward_speed_m_s"] >= 0.5  # m/s over the steady strides (measured 0.59, planned 0.6)
    assert m["walk"]["ik_fk_max_error_m"] < 1e-6  # m: closed-form IK against PyBullet's FK of the URDF
    # free trunk: the multibody ZMP and the contact ZMP are the same point
    assert m["zmp"]["model_vs_contact_rms_m"] < 0.01  # m
    assert m["walk"]["com_tracking_rms_m"] < 0.03  # m: the robot's CoG follows the plan
    # measured ZMP against the plan's (where the feed-forward puts the plan's force): measured 9.9 mm
    # over the run, 11.3 while walking (8.8 single, 20.1 double support); issue 11 asked for 15 mm
    assert m["walk"]["zmp_vs_plan_rms_m"] < 0.02  # m
    assert m["walk"]["zmp_vs_plan_walking_rms_m"] < 0.025  # m
    assert m["walk"]["zmp_vs_plan_single_support_rms_m"] < 0.025  # m
    assert m["walk"]["zmp_vs_plan_double_support_rms_m"] < 0.025  # m
    assert (walk.run_dir / "metrics.json").is_file()
    assert {"walk_cog.png", "walk_zmp_top.png"} <= set(m["outputs"]["figures"])


def test_zmp_follows_the_plan_within_15_mm(walk) -> None:
    assert walk.metrics["walk"]["zmp_vs_plan_rms_m"] <= 0.015  # m (issue 11)


def test_touch_down_is_soft(walk) -> None:
    """The swing foot meets the ground at the stance path's own speed (the heel sinking into its
    sphere as the load comes on): no impulse through the joints. Measured on this walk: 1.36 body
    weights peak total vertical force, touch-down torque peaks at 0.83 of the stance peaks, no
    joint at its limit (the stiff motor: ≈ 1.7 kN impacts, knee and hip at their limits)."""
    m = walk.metrics
    assert m["quality"]["peak_vertical_force_bw"] <= 1.5  # body weights
    assert m["quality"]["torque_limit_fraction"] <= 0.001  # share of samples
    assert m["walk"]["touchdown_torque_ratio"]["max"] <= 1.3  # touch-down peak / stance peak, per joint
    # the toe leaves the ground when planned, the heel meets it when planned (measured on the steady
    # steps: lift-offs 1–3 ms early, touch-downs 2–6 ms early); one 6 ms heel tap at the closing step remains
    assert m["quality"]["spurious_contacts"] <= 1


def test_feet_roll_heel_to_toe_with_double_support(walk) -> None:
    """Issue 11's gait bounds over the steady strides. Measured: H→F→P→S in every stride, double
    support 16.5 % (planned 2 × 0.08 s per 1 s stride: 16 %), stance 58.1 / 58.4 %."""
    g = walk.metrics["gait"]
    for side in ("left", "right"):
        assert g[side]["strides"] >= 7
        assert g[side]["hfps_fraction"] >= 0.8  # heel strike, foot flat, push-off, swing
        assert 55.0 <= g[side]["stance_pct"] <= 65.0  # % of the stride
    assert abs(g["left"]["stance_pct"] - g["right"]["stance_pct"]) <= 3.0  # percentage points
    assert 10.0 <= g["double_support_pct"] <= 25.0  # % of the stride


def test_cog_sways_toward_each_support_foot(walk) -> None:
    from gaitlab.model import preset
    from gaitlab.motion.pattern.walk import plan_walk
    plan = plan_walk(preset("wilson"), pattern="preview", steps=experiments.WALK_STEPS, dt_s=walk.log.dt_s,
                     step_length_m=experiments.WALK_STEP_LENGTH_M, step_period_s=experiments.WALK_STEP_PERIOD_S)
    n = walk.log.n_filled
    com_y = walk.signals.com_in_world_m[:n, 1]
    support = plan.support[:n]
    edges = np.flatnonzero(np.diff(support) != 0) + 1
    intervals = [(a, b) for a, b in zip(np.r_[0, edges], np.r_[edges, n]) if support[a] in (LEFT, RIGHT)]
    assert len(intervals) == experiments.WALK_STEPS
    for a, b in intervals:
        foot_y = plan.foot_position_in_world_m[a, support[a], 1]
        between = plan.foot_position_in_world_m[a, :, 1].mean()  # midline of the two feet
        toward = np.sign(foot_y - between) * (com_y[a:b] - between)
        assert toward.max() > 0.01  # m: the CoG swings over to the support foot's side
        assert toward.mean() > 0.0


def test_stabilizer_recovers_from_a_push(tmp_path, no_figures) -> None:
    """The same lateral push with and without the stabilizer: with it the CoM comes back within 15 mm
    of its plan and the walk goes on (measured: 11 mm at most); on joint impedance alone the trunk
    drifts off and falls (measured: 148 mm off 1 s later, tilted over 20° before its second step)."""
    pushed = experiments.experiment_1(steps=3, push=PUSH, out=tmp_path / "balanced")
    assert pushed.status == "ok", pushed.metrics.get("stopped")
    assert pushed.metrics["walk"]["steps_completed"] == 3
    start = int(round(PUSH[0] / pushed.log.dt_s))
    plan_com = pushed.extra.get("plan_com")
    com = pushed.signals.com_in_world_m[start:start + 1000, :2]
    assert plan_com is not None
    error = np.linalg.norm(com - plan_com[start:start + 1000, :2], axis=1)
    assert error.max() < 0.015  # m over the second after the push
    alone = experiments.experiment_1(steps=3, push=PUSH, balance=False, out=tmp_path / "alone")
    assert alone.status == "fell"


def test_the_thesis_lipm_pattern_walks_twenty_steps(tmp_path, no_figures) -> None:
    """The 3D-LIPM pattern (flat feet) at the same pace meets issue 11's bounds with its 80 ms linear ZMP
    transfer at each switch (gaitlab.motion.pattern.walk.LIPM_DOUBLE_SUPPORT_S). Measured: 0.60 m/s, ZMP vs plan
    6.2 mm RMS (4.8 single, 14.6 double support), peak 1.32 body weights, touch-down torque peaks 0.58 × the
    stance peaks, no joint at its limit, 2 spurious contacts (the first step's swing foot hovering on the 2 %
    threshold). With instant switches each flat foot took the whole load at once: 1.95 body weights, ankle
    roll touch-down peak 2.1 × its stance peak, 18 sub-50 ms contacts, ZMP 21 mm."""
    run = experiments.experiment_1(pattern="lipm", out=tmp_path / "lipm")
    m = run.metrics
    assert run.status == "ok", m.get("stopped")
    assert run.extra["plan"].parameters["double_support_s"] == 0.08  # s (config.json's plan block)
    assert m["walk"]["steps_completed"] == 20
    assert m["walk"]["forward_speed_m_s"] >= 0.5  # m/s (measured 0.60)
    assert m["walk"]["zmp_vs_plan_rms_m"] <= 0.015  # m, issue 11 (measured 0.0062)
    assert m["walk"]["touchdown_torque_ratio"]["max"] <= 1.3  # issue 11 (measured 0.58)
    assert m["quality"]["torque_limit_fraction"] <= 0.001  # share of samples (measured 0)
    assert m["quality"]["peak_vertical_force_bw"] <= 1.5  # body weights, issue 11 (measured 1.32)
    assert m["quality"]["spurious_contacts"] <= 4  # (measured 2; 18 with instant switches)
