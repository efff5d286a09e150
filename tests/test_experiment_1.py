"""Experiment 1 end to end: a short heel-to-toe preview walk of the free biped on the impedance servo."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab import experiments
from gaitlab.motion.lipm import LEFT, RIGHT

#: A lateral push on the trunk while it stands before walking: 60 N for 0.1 s (6 N·s, ≈ 0.06 m/s).
PUSH = (1.3, 0.1, (0.0, 60.0, 0.0))


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    return experiments.experiment_1(steps=4, out=tmp_path_factory.mktemp("e1") / "run")


def test_four_steps_without_falling(walk) -> None:
    m = walk.metrics
    assert walk.status == "ok", m.get("stopped")
    assert m["walk"]["pattern"] == "preview" and m["walk"]["feet"] == "rolling"
    assert m["walk"]["steps_planned"] == 4
    assert m["walk"]["steps_completed"] == 4
    assert m["walk"]["fell"] is False
    assert m["walk"]["ik_fk_max_error_m"] < 1e-6  # m: closed-form IK against PyBullet's FK of the URDF
    # free trunk: the multibody ZMP and the contact ZMP are the same point
    assert m["zmp"]["model_vs_contact_rms_m"] < 0.01  # m
    assert m["walk"]["com_tracking_rms_m"] < 0.03  # m: the robot's CoG follows the plan
    # measured ZMP against the plan's (where the feed-forward puts the plan's force): measured 21 mm
    assert m["walk"]["zmp_vs_plan_walking_rms_m"] < 0.03  # m
    assert m["walk"]["zmp_vs_plan_single_support_rms_m"] is not None
    assert m["walk"]["zmp_vs_plan_double_support_rms_m"] is not None
    assert (walk.run_dir / "metrics.json").is_file()
    assert {"walk_cog.png", "walk_zmp_top.png"} <= set(m["outputs"]["figures"])


def test_touch_down_is_soft(walk) -> None:
    """The swing foot meets the ground at the stance path's own speed (the heel sinking into its
    sphere as the load comes on): no impulse through the joints. Measured on this walk: 1.57 body
    weights peak total vertical force, touch-down torque peaks at 0.68 of the stance peaks, no
    joint at its limit (the stiff motor: ≈ 1.7 kN impacts, knee and hip at their limits)."""
    m = walk.metrics
    assert m["quality"]["peak_vertical_force_bw"] < 1.7  # body weights
    assert m["quality"]["torque_limit_fraction"] <= 0.001  # share of samples
    assert m["walk"]["touchdown_torque_ratio"]["max"] < 1.3  # touch-down peak / stance peak, per joint


def test_feet_roll_heel_to_toe_with_double_support(walk) -> None:
    g = walk.metrics["gait"]
    # 4 steps: the left foot has one steady stride; the right foot's only stride ends with the
    # closing step and is left out of the steady window
    assert g["left"]["phases_seen"] == ["HFPS"]  # heel strike, foot flat, push-off, swing
    assert g["left"]["hfps_fraction"] == 1.0
    assert g["right"]["phases_seen"] in ([], ["HFPS"])
    assert 10.0 <= g["double_support_pct"] <= 30.0  # % (planned 2 × 0.08 s per 1 s stride: 16 %)


def test_cog_sways_toward_each_support_foot(walk) -> None:
    from gaitlab.model import preset
    from gaitlab.motion.walk import plan_walk
    plan = plan_walk(preset("wilson"), pattern="preview", steps=4, dt_s=walk.log.dt_s,
                     step_length_m=experiments.WALK_STEP_LENGTH_M, step_period_s=experiments.WALK_STEP_PERIOD_S)
    n = walk.log.n_filled
    com_y = walk.signals.com_in_world_m[:n, 1]
    support = plan.support[:n]
    edges = np.flatnonzero(np.diff(support) != 0) + 1
    intervals = [(a, b) for a, b in zip(np.r_[0, edges], np.r_[edges, n]) if support[a] in (LEFT, RIGHT)]
    assert len(intervals) == 4
    for a, b in intervals:
        foot_y = plan.foot_position_in_world_m[a, support[a], 1]
        between = plan.foot_position_in_world_m[a, :, 1].mean()  # midline of the two feet
        toward = np.sign(foot_y - between) * (com_y[a:b] - between)
        assert toward.max() > 0.01  # m: the CoG swings over to the support foot's side
        assert toward.mean() > 0.0


def test_stabilizer_recovers_from_a_push(tmp_path) -> None:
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
