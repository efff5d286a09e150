"""Experiment 1 end to end: a short LIPM walk of the free biped that does not fall."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab import experiments
from gaitlab.motion.lipm import LEFT, RIGHT


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    return experiments.experiment_1(steps=4, out=tmp_path_factory.mktemp("e1") / "run")


def test_four_steps_without_falling(walk) -> None:
    m = walk.metrics
    assert walk.status == "ok", m.get("stopped")
    assert m["walk"]["steps_planned"] == 4
    assert m["walk"]["steps_completed"] == 4
    assert m["walk"]["fell"] is False
    assert m["walk"]["ik_fk_max_error_m"] < 1e-6  # m: closed-form IK against PyBullet's FK of the URDF
    # free trunk: the multibody ZMP and the contact ZMP are the same point
    assert m["zmp"]["model_vs_contact_rms_m"] < 0.01  # m
    assert m["walk"]["com_tracking_rms_m"] < 0.03  # m: the robot's CoG follows the plan
    assert (walk.run_dir / "metrics.json").is_file()
    assert {"walk_cog.png", "walk_zmp_top.png"} <= set(m["outputs"]["figures"])


def test_cog_sways_toward_each_support_foot(walk) -> None:
    from gaitlab.motion.walk import plan_walk
    from gaitlab.model import preset
    plan = plan_walk(preset("wilson"), steps=4, dt_s=walk.log.dt_s)  # the plan the run tracked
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
        assert toward.max() > 0.015  # m: the CoG swings over to the support foot's side
        assert toward.mean() > 0.0


def test_gait_metrics_leave_out_the_launch_and_stop_strides(walk) -> None:
    """4 steps (T = 0.55 s): the left foot's one stride from the launch touch-down to the touch-down
    of the last full step is steady (2 T, half of it in stance: LIPM has no double support); the
    right foot's only stride ends with the closing step and is left out, and so are the stop's
    re-loadings. Without the window those strides pull stance and stride time off the plan."""
    from gaitlab.analysis import common_metrics
    from gaitlab.model import preset
    from gaitlab.motion.walk import plan_walk, steady_stride_window_s
    plan = plan_walk(preset("wilson"), steps=4, dt_s=walk.log.dt_s)
    window = steady_stride_window_s(plan)
    m = walk.metrics
    assert m["analysis"]["stride_window_s"] == pytest.approx(list(window))
    left, right = m["gait"]["left"], m["gait"]["right"]
    assert left["strides"] == 1 and right["strides"] == 0 and right["stance_pct"] is None
    assert left["stride_time_s"] == pytest.approx(2 * 0.55, abs=0.02)  # s: two planned step periods
    assert left["stance_pct"] == pytest.approx(50.0, abs=3.0)  # % (no double support planned; touch-downs come early)
    assert m["gait"]["double_support_pct"] < 2.0  # % (none planned)
    everything = common_metrics(walk.log, walk.signals)["gait"]
    assert everything["left"]["strides"] > 1 and everything["right"]["strides"] >= 1
    assert abs(everything["left"]["stride_time_s"] - 1.1) > 0.1  # s: launch and stop strides are shorter
